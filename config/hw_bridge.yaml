# hw_bridge: the only node that touches the orthosis (src/airgait_hw/README.md).  A managed
# (lifecycle) node; every command is clamped to [0, max_pressure_pa] and slew limited, the
# muscles vent to safe_pressure_pa when commands stop, and soft limits, an open wire or a
# device error latch an emergency stop until ~/reset_estop.
/**/hw_bridge:
  ros__parameters:
    autostart: true                 # configure + activate at start (false: lifecycle manager)
    device: fake                    # fake | serial | nidaqmx
    rate_hz: 1000.0                 # Hz, device I/O and joint_states rate (serial: <= 500 on USB)
    max_pressure_pa: 600000.0       # Pa
    safe_pressure_pa: 0.0           # Pa
    watchdog_timeout_s: 0.05        # s
    max_slew_pa_per_s: 5000000.0    # Pa/s (0 -> 0.6 MPa in 120 ms); 0 = no rate limit
    calibration_file: ''            # '' = the shipped nominal config/hw_calibration.yaml
    allow_nominal_calibration: false
    hip_min_rad: -0.35              # rad (-20 deg), soft limits: beyond them -> e-stop
    hip_max_rad: 1.05               # rad (60 deg)
    knee_min_rad: -0.09             # rad (-5 deg)
    knee_max_rad: 1.75              # rad (100 deg)
    diagnostics_rate_hz: 2.0        # Hz, /diagnostics
    serial_port: /dev/ttyACM0
    serial_baud: 921600
    serial_timeout_s: 0.005         # s, longest wait for one DAQ reply
    serial_max_errors: 3            # lost exchanges in a row -> device failed
    nidaqmx_ai_channels: Dev1/ai0,Dev1/ai1
    nidaqmx_ao_channels: Dev1/ao0,Dev1/ao1,Dev1/ao2,Dev1/ao3,Dev1/ao4,Dev1/ao5
    nidaqmx_ai_terminal: rse
    nidaqmx_watchdog_s: 0.1         # s, NI hardware watchdog: AO to 0 V without a write
    nidaqmx_require_watchdog: true  # refuse an NI device without a watchdog timer
