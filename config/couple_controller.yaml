# couple_controller: couples (eqs. 8-9) -> forces over the base force R (eqs. 15-16)
# -> pressures by the inverted PAM fit (eqs. 17-21).  SI units.
/**/couple_controller:
  ros__parameters:
    executor: events                # events | single_threaded (read-only; make bench)
    rate_hz: 200.0                  # Hz, control rate (read-only)
    trigger: timer                  # timer | joint_states: what starts a step (read-only)
    model_config: ''                # model YAML; '' = installed config/airgait_model.yaml
    mode: couple
    base_force_n: 100.0             # N, base (antagonist) force R = joint stiffness
    kp_hip_nm_per_rad: 40.0         # N·m/rad, PD correction (0 = the paper's pure model)
    kp_knee_nm_per_rad: 20.0
    kd_hip_nms_per_rad: 2.0         # N·m·s/rad
    kd_knee_nms_per_rad: 1.0
    max_feedback_nm: 30.0           # N·m, bound on each joint's feedback torque
    use_biarticular: true           # false: mono-articular pairs only (paper's comparison)
    biarticular_share: 0.5          # 1, share of the feasible bi-articular help
    contraction_source: reference   # pose for the contractions: reference | measured
    # Regulator-lag compensation (not in the paper; 0 = off).  ASSUMPTION: the values of
    # the simulated regulators (config/sim_plant_model.yaml); measure them on hardware.
    regulator_tau_s: 0.1            # s, first-order lag compensated by a pressure lead
    regulator_dead_time_s: 0.02     # s, dead time compensated by previewing the reference
    lead_filter_s: 0.01             # s, low-pass on the pressure rate of the lead
    min_pressure_pa: 0.0            # Pa (read-only)
    max_pressure_pa: 600000.0       # Pa (read-only), 0.6 MPa regulators
    input_timeout_s: 0.05           # s, older inputs are stale: command nothing
    velocity_cutoff_hz: 20.0        # Hz, joint-rate estimate low-pass (read-only)
