# Parameter specification of couple_controller (airgait_common.param_spec): the one place
# its parameters, defaults, units, ranges and mutability are written.  The node declares
# these, the settings dataclasses of the model take their defaults and bounds from here,
# and the README's parameter table is generated from it (tools/param_tables.py).  The
# couple law's defaults are the paper's pure model (no feedback, no regulator-lag
# compensation); the shipped tuning is config/couple_controller.yaml, which sets only what
# differs.  The pressure range and slew limit are not parameters: config/safety.yaml.
couple_controller:
  rate_hz:
    type: double
    default_value: 200.0
    description: Control rate
    unit: Hz
    bounds: [10.0, 2000.0]
    read_only: true
  model_config:
    type: string
    default_value: ""
    description: "Model YAML (leg, geometry, PAM fit); empty = shipped airgait_model.yaml"
    read_only: true
  executor:
    type: string
    default_value: events
    description: rclpy executor that spins this node
    choices: [single_threaded, events]
    read_only: true
  realtime_priority:
    type: int
    default_value: 0
    description: "SCHED_FIFO priority of the process (0 = normal scheduling; needs CAP_SYS_NICE or an rtprio limit, else a log line says it runs without)"
    bounds: [0, 98]
    read_only: true
  cpu_affinity:
    type: string
    default_value: ""
    description: "CPU ids the process runs on, e.g. '1' or '0,1' (empty = any)"
    read_only: true
  stall_trace_s:
    type: double
    default_value: 0.2
    description: "The executor's thread held this long (at least three quarters of it), in one callback or off the CPU, writes every thread's Python stack to the log: where the node was held (0 = off)"
    unit: s
    bounds: [0.0, 10.0]
    read_only: true
  trigger:
    type: string
    default_value: timer
    description: "What starts a control step: the rate_hz timer, or each joint_states sample (at most at rate_hz)"
    choices: [timer, joint_states]
    read_only: true
  mode:
    type: string
    default_value: couple
    description: "Control law: couple control, the co-contraction baseline, planned feed-forward where a plan fits (predictive couple control elsewhere), or predictive couple control"
    choices: [couple, cocontraction, plan, mpc]
  # mode plan: couple control with the planned feed-forward and time-varying LQR of
  # `airgait plan` wherever a plan fits the reference (its period within 1 %, the same
  # curve within 0.02 rad, letting go past 0.04 rad), the predictive law of mode mpc
  # elsewhere (start ramp, other speeds): the couple law does not settle at fast gaits
  # under the slew limit.
  plan_dir:
    type: string
    default_value: ""
    description: Folder of plans (airgait plan) for mode plan; empty = plans/ next to the model YAML
    read_only: true
  plan_max_correction_pa:
    type: double
    default_value: 200000.0
    description: "Mode plan: bound on each muscle's LQR feedback correction"
    unit: Pa
    bounds: [0.0, 1000000.0]
    read_only: true
  base_force_n:
    type: double
    default_value: 100.0
    description: "Base (antagonist) force R: the joint stiffness"
    unit: N
    bounds: [0.0, 1500.0]
  kp_hip_nm_per_rad:
    type: double
    default_value: 0.0
    description: Hip proportional feedback gain
    unit: N·m/rad
    bounds: [0.0, 2000.0]
  kp_knee_nm_per_rad:
    type: double
    default_value: 0.0
    description: Knee proportional feedback gain
    unit: N·m/rad
    bounds: [0.0, 2000.0]
  kd_hip_nms_per_rad:
    type: double
    default_value: 0.0
    description: Hip derivative feedback gain
    unit: N·m·s/rad
    bounds: [0.0, 200.0]
  kd_knee_nms_per_rad:
    type: double
    default_value: 0.0
    description: Knee derivative feedback gain
    unit: N·m·s/rad
    bounds: [0.0, 200.0]
  max_feedback_nm:
    type: double
    default_value: 30.0
    description: "Bound on each joint's feedback torque"
    unit: N·m
    bounds: [0.0, 200.0]
  use_biarticular:
    type: bool
    default_value: true
    description: "Use the bi-articular pair (false: mono-articular pairs only)"
  biarticular_share:
    type: double
    default_value: 0.5
    description: Share of the feasible bi-articular help taken by the bi-articular pair
    unit: "1"
    bounds: [0.0, 1.0]
  contraction_source:
    type: string
    default_value: reference
    description: Pose at which muscle contractions are taken
    choices: [reference, measured]
  regulator_tau_s:
    type: double
    default_value: 0.0
    description: Regulator time constant compensated by a pressure lead (0 = off)
    unit: s
    bounds: [0.0, 1.0]
  regulator_dead_time_s:
    type: double
    default_value: 0.0
    description: Regulator dead time compensated by previewing the reference (0 = off)
    unit: s
    bounds: [0.0, 0.5]
  loop_latency_s:
    type: double
    default_value: 0.0
    description: "Loop delay from sample to set-point: the couple law's preview, plan's lead (0 = off)"
    unit: s
    bounds: [0.0, 0.1]
  lead_filter_s:
    type: double
    default_value: 0.01
    description: Low-pass on the pressure rate of the lead
    unit: s
    bounds: [0.001, 1.0]
  # The feedback gain while the commands saturate the slew limit (model/saturation_gain.py):
  # a rate limit's phase lag turned into a gain reduction.  g = max(min_gain, 1 / (1 +
  # sensitivity * (s - threshold))) for a filtered saturation s over the threshold (s: by
  # how many steps' worth of the limit the worst muscle's asked change exceeds it).
  saturation_min_gain:
    type: double
    default_value: 1.0
    description: "Least factor on the feedback (the couple law's PD torque, a plan's LQR correction) while the commands saturate the slew limit (1 = off)"
    unit: "1"
    bounds: [0.05, 1.0]
  saturation_threshold:
    type: double
    default_value: 1.0
    description: "Filtered slew saturation (steps' worth of the limit) at which the couple law's feedback gain begins to fall (a plan's: at 2)"
    unit: "1"
    bounds: [0.0, 5.0]
  saturation_sensitivity:
    type: double
    default_value: 2.0
    description: Fall of 1/gain per unit of filtered saturation over the threshold
    unit: "1"
    bounds: [0.0, 100.0]
  saturation_filter_s:
    type: double
    default_value: 0.1
    description: Time constant of the low-pass on the slew saturation
    unit: s
    bounds: [0.005, 2.0]
  saturation_recovery_s:
    type: double
    default_value: 0.5
    description: Time constant with which the feedback gain rises back
    unit: s
    bounds: [0.01, 10.0]
  saturation_max_hold_s:
    type: double
    default_value: 1.0
    description: "Longest slew saturation the feedback gain answers; past it (the gait's own demand at fast cycles) full gain until the saturation ends"
    unit: s
    bounds: [0.05, 60.0]
  # mode cocontraction: static pressure-contraction model at the co-contraction level (the
  # pressure that pulls cocontraction_force_n at the reference contraction) plus a PID on
  # the joint error, in Pa, added to the agonist and taken from the antagonist.  Tuned on
  # the offline harness for the best 5 s tracking that stays stable at 2 s (ASSUMPTION:
  # the original's values are not published); use_biarticular applies to it too.
  cocontraction_force_n:
    type: double
    default_value: 300.0
    description: "Co-contraction level: tension each muscle holds at its reference contraction"
    unit: N
    bounds: [0.0, 1500.0]
  cocontraction_kp_hip_pa_per_rad:
    type: double
    default_value: 100000.0
    description: Co-contraction hip KP gain on the joint error
    unit: Pa/rad
    bounds: [0.0, 100000000.0]
  cocontraction_ki_hip_pa_per_rad_s:
    type: double
    default_value: 200000.0
    description: Co-contraction hip KI gain on the joint error
    unit: Pa/(rad·s)
    bounds: [0.0, 100000000.0]
  cocontraction_kd_hip_pa_s_per_rad:
    type: double
    default_value: 20000.0
    description: Co-contraction hip KD gain on the joint error
    unit: Pa·s/rad
    bounds: [0.0, 100000000.0]
  cocontraction_kp_knee_pa_per_rad:
    type: double
    default_value: 50000.0
    description: Co-contraction knee KP gain on the joint error
    unit: Pa/rad
    bounds: [0.0, 100000000.0]
  cocontraction_ki_knee_pa_per_rad_s:
    type: double
    default_value: 100000.0
    description: Co-contraction knee KI gain on the joint error
    unit: Pa/(rad·s)
    bounds: [0.0, 100000000.0]
  cocontraction_kd_knee_pa_s_per_rad:
    type: double
    default_value: 10000.0
    description: Co-contraction knee KD gain on the joint error
    unit: Pa·s/rad
    bounds: [0.0, 100000000.0]
  cocontraction_max_correction_pa:
    type: double
    default_value: 300000.0
    description: "Bound on each joint's co-contraction pressure correction"
    unit: Pa
    bounds: [0.0, 1000000.0]
  # mode mpc: predictive couple control (model/mpc.py): a QP per step on the
  # couple-control model with the regulators' lag and dead time and the range and slew
  # limit of safety.yaml, solved by OSQP; a step not solved within mpc_budget_s sends the
  # couple law's command (counted in controller_state.mpc_fallbacks).  Tuned on the
  # harness with a 1 kHz CommandGuard and 5 % muscle hysteresis in the loop; changes
  # rebuild the QP at the next step.
  mpc_horizon_s:
    type: double
    default_value: 0.25
    description: MPC prediction horizon
    unit: s
    bounds: [0.05, 2.0]
  mpc_knots:
    type: int
    default_value: 8
    description: MPC command knots over the horizon
    bounds: [2, 40]
  mpc_weight_angle_per_rad2:
    type: double
    default_value: 30000.0
    description: MPC weight on the joint angle error
    unit: 1/rad²
    bounds: [1.0e-06, 1000000000.0]
  mpc_weight_rate_per_rad2_s2:
    type: double
    default_value: 0.0
    description: MPC weight on the joint rate error
    unit: s²/rad²
    bounds: [0.0, 1000000000.0]
  mpc_weight_effort_per_pa2:
    type: double
    default_value: 1.0e-09
    description: "MPC weight on the distance from the couple law's command"
    unit: 1/Pa²
    bounds: [0.0, 1.0]
  mpc_weight_move_per_pa2:
    type: double
    default_value: 4.0e-09
    description: MPC weight on command changes between steps
    unit: 1/Pa²
    bounds: [0.0, 1.0]
  mpc_base_force_n:
    type: double
    default_value: 100.0
    description: "MPC: base force of the co-contraction it holds within reach"
    unit: N
    bounds: [0.0, 1500.0]
  mpc_disturbance_gain:
    type: double
    default_value: 0.05
    description: "MPC: gain of the disturbance estimate (0 = off)"
    unit: "1"
    bounds: [0.0, 1.0]
  mpc_max_disturbance_rad_s2:
    type: double
    default_value: 50.0
    description: "MPC: bound on each joint's disturbance estimate"
    unit: rad/s²
    bounds: [0.0, 1000.0]
  mpc_min_force_n:
    type: double
    default_value: 0.0
    description: "MPC: force each muscle keeps at the reference contraction"
    unit: N
    bounds: [0.0, 1500.0]
  mpc_budget_s:
    type: double
    default_value: 0.004
    description: "MPC: longest step accepted, past it the couple law commands (0 = none)"
    unit: s
    bounds: [0.0, 1.0]
  mpc_max_iterations:
    type: int
    default_value: 100
    description: "MPC: QP iteration limit"
    bounds: [1, 100000]
  safety_config:
    type: string
    default_value: ""
    description: "Safety rules YAML (pressure range, slew limit); empty = shipped safety.yaml"
    read_only: true
  input_timeout_s:
    type: double
    default_value: 0.05
    description: "Inputs older than this are stale: the controller then commands nothing"
    unit: s
    bounds: [0.001, 1.0]
  # Gaps bridged instead of stopping (model/gaps.py): the gait curve from the last phase
  # and amplitude for a gait_reference gap, the leg predicted with its last tracking error
  # for a joint_states gap; past these the input is stale.
  reference_carry_s:
    type: double
    default_value: 0.25
    description: "A gait_reference gap up to this long is bridged by the gait curve from the last phase and fitted amplitude (0 = off: input_timeout_s applies)"
    unit: s
    bounds: [0.0, 1.0]
  joint_prediction_s:
    type: double
    default_value: 0.05
    description: "A joint_states gap up to this long is bridged by predicting the leg with its last tracking error (0 = off: input_timeout_s applies)"
    unit: s
    bounds: [0.0, 0.2]
  # Engaging (model/engage.py, docs/safety.md H5): when commanding begins or resumes, the
  # error between the leg and the reference is faded out over (largest error / this rate),
  # not handed to the law as a step.  On by default, unlike the other additions to the
  # paper's law: it answers a hazard.  The live controller engages 0.5-1.5 s into
  # gait_reference's start ramp with the leg hanging 10-20 deg off; at the 2 s cycle the
  # couple law engaging with that step fell into a fast orbit on the slew limit and hit
  # the hip's soft limit.
  engage_rate_rad_per_s:
    type: double
    default_value: 0.35
    description: "Mean rate at which the engage blend closes the largest joint error (0 = engage with a step, as the paper's law)"
    unit: rad/s
    bounds: [0.0, 10.0]
  velocity_cutoff_hz:
    type: double
    default_value: 20.0
    description: Low-pass cut-off of the joint-rate estimate
    unit: Hz
    bounds: [0.5, 200.0]
    read_only: true
