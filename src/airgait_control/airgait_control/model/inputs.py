"""The inputs of one control step: the reference motion and the measured state (SI units)."""

from typing import NamedTuple


class Reference(NamedTuple):
    """Desired joint motion at one instant (a ``GaitReference`` sample).

    Attributes
    ----------
    q_hip_rad, q_knee_rad : float
        Joint angles, rad (anatomical, flexion positive).
    qd_hip_rad_s, qd_knee_rad_s : float
        Joint rates, rad/s.
    qdd_hip_rad_s2, qdd_knee_rad_s2 : float
        Joint accelerations, rad/s².
    """

    q_hip_rad: float
    q_knee_rad: float
    qd_hip_rad_s: float = 0.0
    qd_knee_rad_s: float = 0.0
    qdd_hip_rad_s2: float = 0.0
    qdd_knee_rad_s2: float = 0.0


class Measured(NamedTuple):
    """Measured joint state (potentiometer angles and the estimated rates).

    Attributes
    ----------
    q_hip_rad, q_knee_rad : float
        Joint angles, rad.
    qd_hip_rad_s, qd_knee_rad_s : float
        Estimated joint rates, rad/s.
    """

    q_hip_rad: float
    q_knee_rad: float
    qd_hip_rad_s: float = 0.0
    qd_knee_rad_s: float = 0.0
