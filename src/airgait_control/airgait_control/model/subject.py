"""The controller's model of a subject in the orthosis: passive joints and the stance load.

A ``subject:`` section of the model YAML (written by ``airgait subject`` or
``airgait identify``) adds two things to the rigid-body couples of :mod:`.dynamics`:

* the subject's passive joint moments (:class:`~.passive.PassiveJoints`: scaled
  Riener & Edrich curves plus damping), which the muscles must overcome;
* the stance load (:class:`StanceLoad`): on the treadmill, the part of the body weight
  the body-weight support does not carry presses the foot (the ankle point) onto the
  belt; the hip stays on the orthosis frame.  The expected normal force at the
  reference pose is ``N = k · pen`` for a penetration ``pen`` of the ankle below the
  belt, ``k = L / depth`` the contact stiffness that makes a leg on its reference carry
  the unsupported weight ``L = (1 - support) · m_body · g`` at mid-stance, the law the
  simulated treadmill uses, and, with ``friction_feed_forward: true``, the belt friction
  ``F_t = -μ N tanh((v_x - v_belt) / v_slip)`` at the reference foot velocity, with the
  belt at ``-stride_length_m / period_s`` (the period comes with each reference sample,
  :meth:`SubjectDynamics.set_period`).  Their joint torques ``Jᵀ (F_t, N)`` are fed
  forward: a leg that follows its reference meets these forces.  Measured on the harness
  (70 kg, 50 % support, 2 s cycle): the normal force fed forward gives 2.3° / 3.3° RMSE
  (hip / knee) against 3.6° / 5.1° with feedback only; adding the friction makes it
  unstable (the friction at the reference's slip is up to 170 N and changes sign within
  the stance, 20° of hip error), so friction is left to the feedback by default.

:class:`SubjectDynamics` is a :class:`~.dynamics.LegDynamics` whose inverse dynamics
returns the muscle torques that produce a motion against these moments,
``tau = M q̈ + h - tau_passive - tau_stance``; everything else (mass matrix, energies,
forward dynamics of the rigid body) is the rigid body's.
"""

import math
from dataclasses import dataclass

import numpy as np

from airgait_common.errors import ConfigError, get_number

from .dynamics import LegDynamics
from .passive import PassiveJoints

_G = 9.81

#: Depth (m) of the reference ankle below the belt at mid-stance that ``auto`` hip
#: heights aim for: a little preload, so the stance leg carries its load.
DEFAULT_STANCE_DEPTH_M = 0.01
#: Phase of the shipped gait curves at mid-stance (heel strike at 0, toe off near 0.46).
MID_STANCE_PHASE = 0.2


def ankle_point(q_hip, q_knee, thigh_m, shank_m):
    """Ankle position ``(x, y)`` (m) from the hip: x forward, y up; and the Jacobian.

    Returns
    -------
    (float, float, tuple)
        ``x``, ``y`` and ``((dx/dq_hip, dx/dq_knee), (dy/dq_hip, dy/dq_knee))`` (m/rad).
    """
    s1, c1 = math.sin(q_hip), math.cos(q_hip)
    s12, c12 = math.sin(q_hip - q_knee), math.cos(q_hip - q_knee)
    x = thigh_m * s1 + shank_m * s12
    y = -(thigh_m * c1 + shank_m * c12)
    return x, y, ((thigh_m * c1 + shank_m * c12, -shank_m * c12), (x, -shank_m * s12))


def ankle_point_batch(q, thigh_m, shank_m):
    """Batch twin of :func:`ankle_point`: ``x, y`` (N,) and the Jacobian (N, 2, 2)."""
    q = np.asarray(q, dtype=float)
    s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0])
    s12, c12 = np.sin(q[:, 0] - q[:, 1]), np.cos(q[:, 0] - q[:, 1])
    x = thigh_m * s1 + shank_m * s12
    y = -(thigh_m * c1 + shank_m * c12)
    jac = np.empty((q.shape[0], 2, 2))
    jac[:, 0, 0] = thigh_m * c1 + shank_m * c12
    jac[:, 0, 1] = -shank_m * c12
    jac[:, 1, 0] = x
    jac[:, 1, 1] = -shank_m * s12
    return x, y, jac


def reference_contact(thigh_m, shank_m, depth_m=DEFAULT_STANCE_DEPTH_M):
    """Hip height above the belt and belt stride for the shipped gait curves.

    The belt is put ``depth_m`` above the reference ankle at mid-stance, and the belt
    speed is the reference ankle's mean backward speed while it is below the belt, so a
    leg that follows the reference walks with the belt (no slip on average).

    Returns
    -------
    (float, float)
        ``hip_height_m`` (m) and ``stride_length_m`` (m per gait cycle: the belt speed
        is ``stride_length_m / period_s``).
    """
    from .gait_curves import sample_batch

    s = np.linspace(0.0, 1.0, 2001)[:-1]
    b = sample_batch(s, 1.0)
    x, y, jac = ankle_point_batch(b.q, thigh_m, shank_m)
    y_mid = float(np.interp(MID_STANCE_PHASE, s, y))
    hip_height = -y_mid - depth_m
    inside = y < -hip_height
    vx = np.einsum('nj,nj->n', jac[:, 0, :], b.qd)  # at period 1 s: m per cycle
    stride = float(-np.mean(vx[inside])) if inside.any() else 0.0
    return hip_height, stride


@dataclass(frozen=True)
class StanceLoad:
    """The expected stance contact (see the module docstring).

    Attributes
    ----------
    hip_height_m : float
        Hip (orthosis frame) above the belt surface, m.
    unsupported_load_n : float
        ``(1 - support) · m_body · g``, N: the most the belt pushes up.
    contact_stiffness_n_per_m : float
        Foot-belt stiffness, N/m.
    thigh_length_m, shank_length_m : float
        Hip-knee and knee-ankle distances, m.
    friction_coefficient : float
        Foot-belt friction μ fed forward (0 unless ``friction_feed_forward: true``).
    slip_velocity_m_s : float
        Slip speed over which the friction builds up (tanh), m/s.
    stride_length_m : float
        Belt travel per gait cycle, m.
    """

    hip_height_m: float
    unsupported_load_n: float
    contact_stiffness_n_per_m: float
    thigh_length_m: float
    shank_length_m: float
    friction_coefficient: float = 0.0
    slip_velocity_m_s: float = 0.25
    stride_length_m: float = 0.0

    @classmethod
    def from_dict(cls, cfg, thigh_m, shank_m, where='subject.stance'):
        """Read the section; the link lengths come from the leg segments."""
        allowed = {
            'hip_height_m',
            'unsupported_load_n',
            'contact_stiffness_n_per_m',
            'feed_forward',
            'friction_feed_forward',
            'friction_coefficient',
            'slip_velocity_m_s',
            'stride_length_m',
        }
        unknown = sorted(str(k) for k in cfg if k not in allowed)
        if unknown:
            raise ConfigError(
                f'{where}.{unknown[0]}: unknown key (expected one of {", ".join(sorted(allowed))})'
            )
        height = get_number(cfg, 'hip_height_m', where, positive=True)
        if height > thigh_m + shank_m:
            raise ConfigError(
                f'{where}.hip_height_m: {height:g} m is more than the leg '
                f'({thigh_m + shank_m:g} m): the foot never reaches the belt'
            )
        return cls(
            height,
            get_number(cfg, 'unsupported_load_n', where, minimum=0.0, maximum=3000.0),
            get_number(cfg, 'contact_stiffness_n_per_m', where, positive=True),
            thigh_m,
            shank_m,
            get_number(cfg, 'friction_coefficient', where, minimum=0.0, maximum=2.0, default=0.0)
            if cfg.get('friction_feed_forward') is True
            else 0.0,
            get_number(cfg, 'slip_velocity_m_s', where, positive=True, default=0.25),
            get_number(cfg, 'stride_length_m', where, minimum=0.0, maximum=3.0, default=0.0),
        )

    def normal_force(self, q_hip, q_knee):
        """Expected belt normal force at a pose, N (0 in swing)."""
        _, y, _ = ankle_point(q_hip, q_knee, self.thigh_length_m, self.shank_length_m)
        pen = -self.hip_height_m - y
        if pen <= 0.0:
            return 0.0
        return self.contact_stiffness_n_per_m * pen

    def torques(self, q_hip, q_knee, qd_hip=0.0, qd_knee=0.0, belt_speed_m_s=0.0):
        """Joint torques of the expected belt force on the leg, N·m, flexion positive.

        ``belt_speed_m_s`` is the belt's velocity along x (negative: backward).
        """
        n = self.normal_force(q_hip, q_knee)
        if n == 0.0:
            return 0.0, 0.0
        _, _, jac = ankle_point(q_hip, q_knee, self.thigh_length_m, self.shank_length_m)
        ft = 0.0
        if self.friction_coefficient > 0.0:
            vx = jac[0][0] * qd_hip + jac[0][1] * qd_knee
            ft = (
                -self.friction_coefficient
                * n
                * math.tanh((vx - belt_speed_m_s) / self.slip_velocity_m_s)
            )
        return jac[0][0] * ft + jac[1][0] * n, jac[0][1] * ft + jac[1][1] * n

    def torques_batch(self, q, qd=None, belt_speed_m_s=0.0):
        """Batch twin of :meth:`torques`: (N, 2) rad, (N, 2) rad/s -> (N, 2) N·m."""
        _, y, jac = ankle_point_batch(q, self.thigh_length_m, self.shank_length_m)
        pen = np.maximum(-self.hip_height_m - y, 0.0)
        n = self.contact_stiffness_n_per_m * pen
        tau = jac[:, 1, :] * n[:, None]
        if self.friction_coefficient > 0.0 and qd is not None:
            vx = np.einsum('nj,nj->n', jac[:, 0, :], np.asarray(qd, dtype=float))
            ft = (
                -self.friction_coefficient
                * n
                * np.tanh((vx - belt_speed_m_s) / self.slip_velocity_m_s)
            )
            tau += jac[:, 0, :] * ft[:, None]
        return tau


class SubjectDynamics(LegDynamics):
    """Rigid-body leg plus the subject's passive moments and the stance load.

    Parameters
    ----------
    params : LegParams
        Effective (subject + orthosis) links.
    passive : PassiveJoints or None
    stance : StanceLoad or None
        Fed forward only when given.
    """

    def __init__(self, params, passive=None, stance=None):
        super().__init__(params)
        self.passive = passive
        self.stance = stance
        self.belt_speed_m_s = 0.0

    def set_period(self, period_s):
        """The gait period (s) of the reference: sets the expected belt speed."""
        if self.stance is not None and math.isfinite(period_s) and period_s > 0.0:
            self.belt_speed_m_s = -self.stance.stride_length_m / period_s

    def external_torques(self, q_hip, q_knee, qd_hip, qd_knee):
        """Passive plus stance torques on the leg at a state, N·m, flexion positive."""
        th = tk = 0.0
        if self.passive is not None:
            th, tk = self.passive.torques(q_hip, q_knee, qd_hip, qd_knee)
        if self.stance is not None:
            sh, sk = self.stance.torques(q_hip, q_knee, qd_hip, qd_knee, self.belt_speed_m_s)
            th += sh
            tk += sk
        return th, tk

    def inverse_dynamics(self, q_hip, q_knee, qd_hip, qd_knee, qdd_hip, qdd_knee):
        """Muscle torques for a motion against the subject: ``M q̈ + h - tau_ext``, N·m."""
        tau_h, tau_k = super().inverse_dynamics(q_hip, q_knee, qd_hip, qd_knee, qdd_hip, qdd_knee)
        eh, ek = self.external_torques(q_hip, q_knee, qd_hip, qd_knee)
        return tau_h - eh, tau_k - ek

    def bias_batch(self, q, qd):
        """Bias of N states with the subject's torques in it, ``h - tau_ext``, (N, 2) N·m.

        :meth:`inverse_dynamics_batch` and :meth:`forward_dynamics_batch` of the rigid body
        go through it, so they are the subject's too (muscle torques in and out).
        """
        tau = super().bias_batch(q, qd)
        q = np.asarray(q, dtype=float)
        if self.passive is not None:
            tau -= self.passive.torques_batch(q, qd)
        if self.stance is not None:
            tau -= self.stance.torques_batch(q, qd, self.belt_speed_m_s)
        return tau


def subject_dynamics_from_dict(params, cfg, where='subject'):
    """:class:`SubjectDynamics` from the ``subject:`` section and the effective links."""
    if not hasattr(cfg, 'get'):
        raise ConfigError(f'{where}: expected a mapping, got {type(cfg).__name__}')
    allowed = {'body', 'passive', 'stance', 'source'}
    unknown = sorted(str(k) for k in cfg if k not in allowed)
    if unknown:
        raise ConfigError(
            f'{where}.{unknown[0]}: unknown key (expected one of {", ".join(sorted(allowed))})'
        )
    passive = (
        PassiveJoints.from_dict(cfg['passive'], f'{where}.passive') if 'passive' in cfg else None
    )
    stance = None
    if 'stance' in cfg:
        st = cfg['stance']
        if not hasattr(st, 'get'):
            raise ConfigError(f'{where}.stance: expected a mapping')
        if st.get('feed_forward', True) not in (True, False):
            raise ConfigError(f'{where}.stance.feed_forward: expected true or false')
        if st.get('feed_forward', True):
            stance = StanceLoad.from_dict(
                st, params.thigh.length_m, params.shank.length_m, f'{where}.stance'
            )
    return SubjectDynamics(params, passive, stance)


def unsupported_load_n(body_mass_kg, support_fraction):
    """``(1 - support) · m · g``: the body weight the harness does not carry, N."""
    return (1.0 - support_fraction) * body_mass_kg * _G
