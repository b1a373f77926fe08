# The one safety configuration of the orthosis.  hw_bridge, sim_plant and the offline
# harness all build their command guard and sensor interlocks from this file
# (airgait_common.safety_config), and the controllers take their pressure range and slew
# limit from it, so every loop applies the same rules.  Why each number is what it is:
# docs/safety.md.
pressure:
  min_pa: 0.0                 # Pa, regulators cannot make vacuum
  max_pa: 600000.0            # Pa, highest set-point of every muscle (0.6 MPa)
  safe_pa: 0.0                # Pa, vent pressure (watchdog, e-stop, stop)
  max_slew_pa_per_s: 4900000.0  # Pa/s, set-point rate limit: from the single-channel hazard
watchdog_timeout_s: 0.05      # s, set-points held this long after the last valid command,
command_loss_ramp_pa_per_s: 2000000.0  # Pa/s, then down to safe_pa at this rate (0 = vent
                              # at once); the hazard analysis: docs/safety.md, H2
max_command_age_s: 0.1        # s, a command from an older joint sample is refused, as is
                              # one from the future, out of order, or from before a
                              # command loss (docs/safety.md, H2)
update_rate_hz: 1000.0        # Hz, rate the set-points are updated (the bridge's I/O rate)
soft_limits_rad:              # beyond them: emergency stop
  hip_min: -0.35              # rad (-20 deg)
  hip_max: 1.05               # rad (60 deg)
  knee_min: -0.09             # rad (-5 deg)
  knee_max: 1.75              # rad (100 deg)
# The hazard the slew limit bounds (docs/safety.md): within the long-latency stretch
# reflex time, one channel's command error may add at most the peak hip moment of normal
# gait at the worst pose.  A test checks max_slew_pa_per_s against it on the shipped model.
hazard:
  reaction_time_s: 0.1        # s, long-latency stretch reflex
  max_fault_torque_nm: 70.0   # N·m, peak hip moment of normal gait (~1 N·m/kg, 70 kg)
