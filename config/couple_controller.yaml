# couple_controller: couples (eqs. 8-9) -> forces over the base force R (eqs. 15-16)
# -> pressures by the inverted PAM fit (eqs. 17-21).  SI units.  mode: cocontraction runs the
# baseline instead (AIRGAIT's earlier co-contraction position control, reconstructed: see
# airgait_control/model/cocontraction.py); the mode can be switched at run time.
/**/couple_controller:
  ros__parameters:
    executor: events                # events | single_threaded (read-only; make bench)
    # SCHED_FIFO priority (0 = normal scheduling) and CPU set (read-only; refused by the OS
    # without CAP_SYS_NICE or an rtprio limit: the node logs it and runs normally)
    realtime_priority: 30
    cpu_affinity: ''                # '' = any CPU, e.g. '1'
    rate_hz: 200.0                  # Hz, control rate (read-only)
    trigger: timer                  # timer | joint_states: what starts a step (read-only)
    model_config: ''                # model YAML; '' = installed config/airgait_model.yaml
    mode: couple                    # couple | cocontraction | plan | mpc (run-time changeable)
    # mode plan: couple control with the planned feed-forward and time-varying LQR of
    # `airgait plan` wherever a plan fits the reference (its period within 1 %, the same
    # curve within 0.02 rad), the predictive law of mode mpc elsewhere (start ramp, other
    # speeds).  At the 1 s cycle on the loop with the bridge's rules and the live timing:
    # hip/knee RMSE 1.41/2.72 deg; the couple law leaves the soft limits there.
    plan_dir: ''                    # plans (*.npz); '' = plans/ next to the model YAML
    plan_max_correction_pa: 200000.0  # Pa, bound on each muscle's LQR correction (read-only)
    # N, base (antagonist) force R = joint stiffness.  225 N on the loop with the bridge's
    # slew limit and the live timing (`airgait experiment`, 2 s cycle, three timing seeds):
    # hip/knee RMSE 1.0/1.1-1.2 deg; 300 N falls into a 3-5/8-15 deg orbit there, 150 N
    # tracks the hip to 1.5 deg.
    base_force_n: 225.0
    kp_hip_nm_per_rad: 40.0         # N·m/rad, PD correction (0 = the paper's pure model)
    kp_knee_nm_per_rad: 20.0
    kd_hip_nms_per_rad: 2.0         # N·m·s/rad
    kd_knee_nms_per_rad: 1.0
    max_feedback_nm: 30.0           # N·m, bound on each joint's feedback torque
    use_biarticular: true           # false: mono-articular pairs only (paper's comparison)
    biarticular_share: 0.8          # 1, share of the feasible bi-articular help (0.5 -> 0.8:
                                    # 1 s knee RMSE 6.2 -> 5.5 deg, 2 s and 5 s unchanged)
    contraction_source: reference   # pose for the contractions: reference | measured
    # Regulator-lag compensation (not in the paper; 0 = off).  ASSUMPTION: the values of
    # the simulated regulators (config/sim_plant_model.yaml); measure them on hardware.
    regulator_tau_s: 0.1            # s, first-order lag compensated by a pressure lead
    regulator_dead_time_s: 0.02     # s, dead time compensated by previewing the reference
    lead_filter_s: 0.01             # s, low-pass on the pressure rate of the lead
    # mode cocontraction: static pressure-contraction model at the co-contraction level
    # (pressure that pulls cocontraction_force_n at the reference contraction) plus a PID on
    # the joint error, in Pa, added to the agonist and taken from the antagonist.  Tuned on
    # the offline harness for the best 5 s tracking that stays stable at 2 s (ASSUMPTION:
    # the original's values are not published).
    cocontraction_force_n: 300.0            # N
    cocontraction_kp_hip_pa_per_rad: 100000.0
    cocontraction_kp_knee_pa_per_rad: 50000.0
    cocontraction_ki_hip_pa_per_rad_s: 200000.0
    cocontraction_ki_knee_pa_per_rad_s: 100000.0
    cocontraction_kd_hip_pa_s_per_rad: 20000.0
    cocontraction_kd_knee_pa_s_per_rad: 10000.0
    cocontraction_max_correction_pa: 300000.0   # Pa, bound on each joint's correction
    # mode mpc: predictive couple control (airgait_control/model/mpc.py): a QP per step on
    # the couple-control model with the regulators' lag and dead time and the range and
    # slew limit of safety.yaml, solved by OSQP; a step not solved within mpc_budget_s sends
    # the couple law's command (counted in controller_state.mpc_fallbacks).  Tuned on the
    # harness with a 1 kHz CommandGuard and 5 % muscle hysteresis in the loop.
    mpc_horizon_s: 0.25                 # s, prediction horizon (dead time + ~2 lags)
    mpc_knots: 8                        # command knots over the horizon (6 variables each)
    mpc_weight_angle_per_rad2: 30000.0  # 1/rad², tracking weight per step
    mpc_weight_rate_per_rad2_s2: 0.0    # s²/rad²
    mpc_weight_effort_per_pa2: 1.0e-9   # 1/Pa², distance from the couple law's commands
    mpc_base_force_n: 100.0             # N, co-contraction of those commands (less
                                        # hysteresis friction than the couple law's 300 N)
    mpc_weight_move_per_pa2: 4.0e-9     # 1/Pa², command changes (smoothness)
    mpc_min_force_n: 0.0                # N, force floor per muscle (0: pressure >= min)
    mpc_disturbance_gain: 0.05          # 1/step, offset-free disturbance estimate
    mpc_max_disturbance_rad_s2: 50.0    # rad/s²
    mpc_budget_s: 0.004                 # s, longest step (wall clock) before the fallback
    mpc_max_iterations: 100             # OSQP iterations per step
    safety_config: ''               # '' = config/safety.yaml: pressure range and slew limit
    input_timeout_s: 0.05           # s, older inputs are stale: command nothing
    # Gaps bridged instead of stopping (airgait_control/model/gaps.py): the gait curve from
    # the last phase and amplitude for a gait_reference gap, the leg predicted with its last
    # tracking error for a joint_states gap; past these the input is stale.
    reference_carry_s: 0.25         # s (0 = off)
    joint_prediction_s: 0.05        # s (0 = off)
    velocity_cutoff_hz: 20.0        # Hz, joint-rate estimate low-pass (read-only)
