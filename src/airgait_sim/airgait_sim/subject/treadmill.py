"""The treadmill under the foot: compliant contact with friction, belt at the gait speed.

The hip stays on the orthosis frame; the belt surface is ``hip_height_m`` below it.  The
foot is the ankle point (:func:`airgait_control.model.subject.ankle_point`).  While the
ankle is below the belt by ``pen`` (m), moving at ``v = J q̇``:

* normal force ``N = k pen + c max(0, -v_y)``, never pulling: the series compliance of
  foot, belt and body-weight support.  ``stiffness_n_per_m: auto`` calibrates it so that
  a leg on its reference at mid-stance (``stance_depth_m`` below the belt) carries the
  unsupported weight ``L = (1 - support) · m_body · g``: ``k = L / stance_depth_m``.  The
  support carries the rest of the body; a leg that pushes deeper carries more, one that
  gives way carries less, a stable spring rather than a constant force (a constant
  force has no restoring term, and with the hip held on the frame the foot would drift
  through the belt);
* friction ``F_t = -μ N tanh((v_x - v_belt) / v_slip)`` with the belt moving backward at
  ``v_belt = -stride_length_m / period_s`` (the gait speed of the reference), a smooth
  Coulomb law whose slope the fixed plant step can integrate.

The joint torques are ``Jᵀ (F_t, N)``.  Without damping and friction the contact is
conservative with the energy ``½ k pen²`` (:meth:`Treadmill.energy`), which
``tests/sim/test_subject.py`` checks.
"""

import dataclasses
import math
from dataclasses import dataclass

from airgait_common.errors import ConfigError, get_number
from airgait_control.model.subject import ankle_point


@dataclass(frozen=True)
class TreadmillParams:
    """Treadmill contact settings (SI); see the module docstring."""

    hip_height_m: float
    support_fraction: float
    stiffness_n_per_m: object  # float, or 'auto' (L / stance_depth_m)
    damping_n_s_per_m: float
    friction_coefficient: float
    slip_velocity_m_s: float
    stride_length_m: float

    @classmethod
    def from_dict(cls, cfg, where='treadmill', *, auto_height=None, auto_stride=None):
        """Read the section; ``hip_height_m`` / ``stride_length_m`` may be ``auto``."""
        allowed = {
            'enabled',
            'hip_height_m',
            'body_weight_support',
            'stiffness_n_per_m',
            'damping_n_s_per_m',
            'friction_coefficient',
            'slip_velocity_m_s',
            'stride_length_m',
            'stance_depth_m',
        }
        unknown = sorted(str(k) for k in cfg if k not in allowed)
        if unknown:
            raise ConfigError(
                f'{where}.{unknown[0]}: unknown key (expected one of {", ".join(sorted(allowed))})'
            )
        height = (
            auto_height
            if cfg.get('hip_height_m', 'auto') == 'auto'
            else get_number(cfg, 'hip_height_m', where, positive=True)
        )
        stride = (
            auto_stride
            if cfg.get('stride_length_m', 'auto') == 'auto'
            else get_number(cfg, 'stride_length_m', where, minimum=0.0, maximum=3.0)
        )
        return cls(
            height,
            get_number(cfg, 'body_weight_support', where, minimum=0.0, maximum=1.0),
            'auto'
            if cfg.get('stiffness_n_per_m', 'auto') == 'auto'
            else get_number(cfg, 'stiffness_n_per_m', where, positive=True, maximum=1.0e6),
            get_number(cfg, 'damping_n_s_per_m', where, minimum=0.0, default=0.0),
            get_number(cfg, 'friction_coefficient', where, minimum=0.0, maximum=2.0, default=0.0),
            get_number(cfg, 'slip_velocity_m_s', where, positive=True, default=0.25),
            stride,
        )


class Treadmill:
    """Belt contact of the ankle point for a leg of the given link lengths.

    Parameters
    ----------
    params : TreadmillParams
    body_mass_kg : float
    thigh_m, shank_m : float
        Hip-knee and knee-ankle distances, m.
    gravity_mps2 : float
    """

    def __init__(self, params, body_mass_kg, thigh_m, shank_m, gravity_mps2=9.81):
        if params.hip_height_m >= thigh_m + shank_m:
            raise ConfigError(
                f'treadmill.hip_height_m: {params.hip_height_m:g} m: the foot '
                f'never reaches the belt (leg {thigh_m + shank_m:g} m)'
            )
        self.load_n = (1.0 - params.support_fraction) * body_mass_kg * gravity_mps2
        if params.stiffness_n_per_m == 'auto':
            from airgait_control.model.subject import DEFAULT_STANCE_DEPTH_M

            params = dataclasses.replace(
                params, stiffness_n_per_m=max(self.load_n, 1.0) / DEFAULT_STANCE_DEPTH_M
            )
        self.params = params
        self.thigh_m = thigh_m
        self.shank_m = shank_m
        self.belt_speed_m_s = 0.0
        self.last_force = (0.0, 0.0)

    def set_period(self, period_s):
        """Belt speed for a gait period: ``-stride_length_m / period_s`` (backward)."""
        if math.isfinite(period_s) and period_s > 0.0:
            self.belt_speed_m_s = -self.params.stride_length_m / period_s

    def force(self, q_hip, q_knee, qd_hip, qd_knee):
        """Belt force on the ankle ``(F_t, N)`` (N) and the Jacobian at a state."""
        x, y, jac = ankle_point(q_hip, q_knee, self.thigh_m, self.shank_m)
        p = self.params
        pen = -p.hip_height_m - y
        if pen <= 0.0:
            return 0.0, 0.0, jac
        vx = jac[0][0] * qd_hip + jac[0][1] * qd_knee
        vy = jac[1][0] * qd_hip + jac[1][1] * qd_knee
        n = p.stiffness_n_per_m * pen + (p.damping_n_s_per_m * -vy if vy < 0.0 else 0.0)
        n = max(n, 0.0)
        ft = (
            -p.friction_coefficient
            * n
            * math.tanh((vx - self.belt_speed_m_s) / p.slip_velocity_m_s)
        )
        return ft, n, jac

    def torques(self, q_hip, q_knee, qd_hip, qd_knee):
        """Joint torques ``Jᵀ F`` of the belt force, N·m, flexion positive."""
        ft, n, jac = self.force(q_hip, q_knee, qd_hip, qd_knee)
        if n == 0.0:
            return 0.0, 0.0
        return jac[0][0] * ft + jac[1][0] * n, jac[0][1] * ft + jac[1][1] * n

    def energy(self, q_hip, q_knee):
        """Elastic energy of the contact spring, J (the conservative part)."""
        _, y, _ = ankle_point(q_hip, q_knee, self.thigh_m, self.shank_m)
        pen = -self.params.hip_height_m - y
        return 0.5 * self.params.stiffness_n_per_m * pen * pen if pen > 0.0 else 0.0

    def max_slope(self):
        """Largest force gradients ``(k, c, μ L / v_slip)`` the plant must integrate."""
        p = self.params
        return (
            p.stiffness_n_per_m,
            p.damping_n_s_per_m,
            p.friction_coefficient * self.load_n / p.slip_velocity_m_s,
        )
