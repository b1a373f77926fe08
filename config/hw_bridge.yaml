# hw_bridge: the only node that touches the orthosis (src/airgait_hw/README.md).  A managed
# (lifecycle) node; every command is clamped and slew limited, the muscles vent when
# commands stop, and soft limits, an open wire or a device error latch an emergency stop
# until ~/reset_estop: the rules and their numbers are in config/safety.yaml.  Every
# parameter, its default, unit and range is in src/airgait_hw/airgait_hw/params/hw_bridge.yaml
# (README, "Parameters"); this file sets only what differs.  The NI defaults are a
# cDAQ-9185 with an NI 9201 (slot 1) and two NI 9263 (slots 2, 3); a serial DAQ on USB
# runs at rate_hz <= 500.
/**/hw_bridge:
  ros__parameters:
    realtime_priority: 40           # SCHED_FIFO: the I/O loop and its watchdog, highest
