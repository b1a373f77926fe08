# couple_controller: couples (eqs. 8-9) -> forces over the base force R (eqs. 15-16)
# -> pressures by the inverted PAM fit (eqs. 17-21).  SI units.  Every parameter, its
# default (the couple law's: the paper's pure model), unit and range is in
# src/airgait_control/airgait_control/params/couple_controller.yaml (README, "Parameters");
# this file sets only what the shipped controller changes, and a test refuses a key that
# is unknown, invalid or equal to its default.  The pressure range and the slew limit are
# the bridge's: config/safety.yaml.  mode (couple | cocontraction | plan | mpc) can be
# switched at run time.
/**/couple_controller:
  ros__parameters:
    # SCHED_FIFO priority (read-only; refused by the OS without CAP_SYS_NICE or an rtprio
    # limit: the node logs it and runs normally)
    realtime_priority: 30
    # N, base (antagonist) force R = joint stiffness.  225 N on the loop with the bridge's
    # slew limit and the live timing (`airgait experiment`, 2 s cycle, timing seeds 0-6):
    # hip/knee RMSE 0.90-1.00/0.77-0.94 deg; 300 N falls into a 3-5/8-15 deg orbit there,
    # 200 N tracks the hip to 1.1 deg, 250 N the knee to 1.3 deg.
    base_force_n: 225.0
    kp_hip_nm_per_rad: 40.0         # N·m/rad, PD correction (0 = the paper's pure model)
    kp_knee_nm_per_rad: 20.0
    kd_hip_nms_per_rad: 3.0         # N·m·s/rad (2 -> 3: 2 s hip RMSE 1.04 -> 0.97 deg)
    kd_knee_nms_per_rad: 1.0
    biarticular_share: 0.8          # 1, share of the feasible bi-articular help (0.5 -> 0.8:
                                    # 1 s knee RMSE 6.2 -> 5.5 deg, 2 s and 5 s unchanged)
    # Regulator-lag compensation (not in the paper).  ASSUMPTION: the values of the
    # simulated regulators (config/sim_plant_model.yaml); measure them on hardware.  The
    # shipped plans (config/plans/) and mode mpc's regulator model use these two values.
    regulator_tau_s: 0.1            # s, first-order lag compensated by a pressure lead
    regulator_dead_time_s: 0.02     # s, dead time compensated by previewing the reference
    # s, the loop's own delay: about 1 ms sample-to-command (config/live_timing.yaml),
    # half the 5 ms control period held, and the slew limit's lag.  The couple law previews
    # the reference by it on top of the dead time, and mode plan takes its feed-forward
    # that far ahead.  Harness with the bridge's rules and the live timing, timing seeds
    # 0-6: with the dead time alone the leg lags by 11-15 ms at the 2 s cycle; 10 ms more
    # takes the couple law's knee from 1.1-1.2 to 0.8-0.9 deg (lag 5 ms), recovering
    # from 60-200 ms silences as before (`airgait stalls --harness`), and the 1 s plan
    # from 1.2/2.2 to 0.8-0.9/1.7-1.8 deg.
    loop_latency_s: 0.01
    # While the feedback drives the commands into the slew limit, the PD correction falls
    # to as little as 0.3 of its gain: the limit's phase lag otherwise turns the 1 deg orbit
    # at the 2 s cycle into a growing knee oscillation after a 100-200 ms command loss
    # (harness: 5 e-stops in 16 silences; README, "Stalls and command loss").  The
    # undisturbed walk stays at full gain.
    saturation_min_gain: 0.3
