# hw_bridge: the only node that touches the orthosis.  Every command is clamped to
# [0, max_pressure_pa]; the muscles vent to safe_pressure_pa when commands stop.
/**/hw_bridge:
  ros__parameters:
    device: fake                    # device back-end
    rate_hz: 1000.0                 # Hz, device I/O and joint_states rate
    max_pressure_pa: 600000.0       # Pa
    safe_pressure_pa: 0.0           # Pa
    watchdog_timeout_s: 0.05        # s
    max_slew_pa_per_s: 0.0          # Pa/s, 0 = no rate limit
    hip_offset_v: 2.5               # V at the zero pose (calibration, see issue 6)
    hip_gain_rad_per_v: 1.0         # rad/V
    knee_offset_v: 2.5
    knee_gain_rad_per_v: 1.0
