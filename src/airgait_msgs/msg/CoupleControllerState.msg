# Everything needed to diagnose one control step of couple_controller.
#
# Joint 2-vectors are ordered (hip, knee); muscle 6-vectors follow MusclePressures.
# Angles anatomical, flexion positive (airgait_common.conventions).
std_msgs/Header header

# Active mode, the value of couple_controller's `mode` parameter: 'couple',
# 'cocontraction', 'plan' or 'mpc'.  (The experiments' 'couple_mono' is mode 'couple'
# with use_biarticular false: this field reads 'couple' then.)
string mode
# True when this step published a pressure_command; False with the reason in status.
bool commanding
string status
# Sequence number of the control step, and the stamp of the joint_states sample used.
uint64 step
builtin_interfaces/Time joint_state_stamp

float64[2] reference_position_rad
float64[2] reference_velocity_rad_s
float64[2] reference_acceleration_rad_s2
float64[2] measured_position_rad
float64[2] measured_velocity_rad_s
# reference - measured
float64[2] tracking_error_rad

# The paper's couples (eqs. 8-9, N·m): C1 at the hip, C2 at the knee (paper signs),
# and the anatomical joint torques actually allocated (feedforward + feedback), N·m.
float64 couple_c1_nm
float64 couple_c2_nm
float64[2] joint_torque_nm

float64[6] contraction
float64[6] force_n
float64[6] pressure_pa
# Per muscle: the force could not be produced within [min, max] pressure (clamped).
bool[6] clamped
# Per muscle: the contraction was outside the PAM fit's range and was clipped to it.
bool[6] contraction_clipped
# Per muscle: the command was held back at the bridge's slew limit (safety.yaml), so it
# moved no faster than hw_bridge passes set-points.
bool[6] slew_limited
# Share of the feedback correction applied this step, in [saturation_min_gain, 1]: below 1
# while the couple law lowers its PD feedback, or a plan its LQR correction, on the slew
# limit (couple_controller's saturation_* parameters); 1 in the other modes and when nothing
# is commanded.
float64 feedback_gain

# Mode mpc: whether this step's command is the solved QP's; if not, why the couple law's
# was sent instead (infeasible, unsolved, timeout, non-finite, error, or overrun: not
# solved at all, in the back-off after a timeout); the QP's solve and
# the whole step's time (s) and its iterations.  mpc_fallbacks counts the steps that fell
# back since start (all modes show it).
bool mpc_solved
string mpc_fallback
float64 mpc_solve_time_s
float64 mpc_step_time_s
uint32 mpc_iterations
uint64 mpc_fallbacks

# Inputs refused since start (airgait_control.model.inputs): joint_states and
# gait_reference samples that failed the checks (each counted, the previous good sample
# kept), the reason of the last one, and parameter changes refused (unknown name, type,
# range, read-only or a rule of the node).
uint64 joint_states_rejected
uint64 gait_reference_rejected
string last_input_rejection
uint64 parameter_changes_rejected
