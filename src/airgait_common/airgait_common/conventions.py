"""Joint and muscle conventions: the one place where signs, zero pose and order are fixed.

Joint angles (what ``sensor_msgs/JointState`` carries, names ``hip`` and ``knee``)
-----------------------------------------------------------------------------------
Anatomical, in radians, flexion positive; zero pose is upright standing with thigh
and shank vertical below the hip:

* ``q_hip``  > 0: thigh swung forward (hip flexion);
* ``q_knee`` > 0: shank folded backward (knee flexion).

Human knee flexion rotates the shank opposite to hip flexion.  The paper's dynamics
(eqs. 8-9) use link angles in one rotational sense with gravity as ``cos``, i.e. the
thigh angle measured from the forward horizontal and the knee angle relative to the
thigh in the same sense.  The mapping, used everywhere the paper's θ appear, is::

    θ1 = q_hip - π/2          (thigh hanging straight down: θ1 = -π/2)
    θ2 = -q_knee              (shank absolute angle θ1 + θ2)
    C1 = τ_hip                (hip flexion couple, N·m)
    C2 = -τ_knee              (τ_knee: knee flexion couple, N·m)

Muscle order (``airgait_msgs/MusclePressures`` and every 6-vector here)
-----------------------------------------------------------------------
``hip_flexor, hip_extensor, knee_extensor, knee_flexor, rectus_femoris, hamstring``;
the last two are bi-articular (rectus femoris: hip flexor + knee extensor; hamstring:
hip extensor + knee flexor).
"""

import math

JOINTS = ('hip', 'knee')
HIP, KNEE = 0, 1

MUSCLES = (
    'hip_flexor',
    'hip_extensor',
    'knee_extensor',
    'knee_flexor',
    'rectus_femoris',
    'hamstring',
)
HIP_FLEXOR, HIP_EXTENSOR, KNEE_EXTENSOR, KNEE_FLEXOR, RECTUS_FEMORIS, HAMSTRING = range(6)
N_MUSCLES = 6

_HALF_PI = 0.5 * math.pi


def paper_angles(q_hip, q_knee):
    """Map anatomical joint angles (rad) to the paper's θ1, θ2 (rad)."""
    return q_hip - _HALF_PI, -q_knee


def joint_angles(theta1, theta2):
    """Map the paper's θ1, θ2 (rad) back to anatomical ``(q_hip, q_knee)`` (rad)."""
    return theta1 + _HALF_PI, -theta2


def paper_rates(qd_hip, qd_knee):
    """Map anatomical joint rates (rad/s or rad/s²) to the paper's θ̇1, θ̇2."""
    return qd_hip, -qd_knee


def joint_torques(c1, c2):
    """Map the paper's couples C1, C2 (N·m) to anatomical ``(τ_hip, τ_knee)`` (N·m)."""
    return c1, -c2


def paper_couples(tau_hip, tau_knee):
    """Map anatomical joint torques (N·m) to the paper's couples ``(C1, C2)`` (N·m)."""
    return tau_hip, -tau_knee
