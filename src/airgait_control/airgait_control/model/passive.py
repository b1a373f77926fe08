"""Passive elastic joint moments of the human hip and knee (Riener & Edrich 1999), + damping.

Riener R., Edrich T. (1999), "Identification of passive elastic joint moments in the lower
extremities", J. Biomech. 32(5):539-544, fitted a double exponential per joint to the
passive moments of ten relaxed subjects, with the angles of the neighbouring joints in
the exponents (the bi-articular muscles: hamstrings, rectus femoris, gastrocnemius)::

    M_H = exp(1.4655 - 0.0034 φK - 0.0750 φH) - exp(1.3403 - 0.0226 φK + 0.0305 φH) + 8.072
    M_K = exp(1.800 - 0.0460 φA - 0.0352 φK + 0.0217 φH)
          - exp(-3.971 - 0.0004 φA + 0.0495 φK - 0.0128 φH) - 4.820 + exp(2.220 - 0.150 φK)

with angles in degrees (hip and knee flexion positive, ankle φA plantar flexion positive)
and moments in N·m, flexion positive.  That is this stack's convention
(:mod:`.conventions`), so ``tau_hip = M_H`` and ``tau_knee = M_K`` with the angles
converted from rad.  The orthosis has no ankle joint: the foot is held at the neutral
ankle angle ``ankle_deg`` (default 0°).

A subject is this published mean curve times a stiffness scale per joint (1 = the
published mean; spastic or contracted joints are stiffer), plus viscous joint damping
``-b q̇``.  The model is linear in the scales and the dampings, which is what the
identification (``airgait identify``) estimates.

The published model is not a potential field: ∂M_H/∂φK ≠ ∂M_K/∂φH, so it can do net
work around a closed loop in (hip, knee); over a gait cycle that work is small
(``tests/model/test_passive.py`` measures it).
"""

import math
from dataclasses import dataclass

import numpy as np

from airgait_common.errors import ConfigError, InputError, get_number

_DEG = 180.0 / math.pi

#: Published coefficients (Riener & Edrich 1999), angles in degrees, moments in N·m.
HIP_COEFFICIENTS = {
    'a': (1.4655, -0.0034, -0.0750),
    'b': (1.3403, -0.0226, 0.0305),
    'offset_nm': 8.072,
}
KNEE_COEFFICIENTS = {
    'a': (1.800, -0.0460, -0.0352, 0.0217),
    'b': (-3.971, -0.0004, 0.0495, -0.0128),
    'offset_nm': -4.820,
    'stop': (2.220, -0.150),
}

#: Joint range over which Riener & Edrich measured (deg): hip -20..+90 (knee 0..90);
#: outside it the exponentials are extrapolated.
MEASURED_RANGE_DEG = {'hip': (-20.0, 90.0), 'knee': (0.0, 110.0)}


def riener_edrich_moments(q_hip, q_knee, ankle_deg=0.0):
    """Published mean passive moments ``(M_hip, M_knee)`` (N·m, flexion positive).

    Parameters
    ----------
    q_hip, q_knee : float
        Anatomical hip and knee angles, rad, flexion positive.
    ankle_deg : float
        Ankle angle, deg, plantar flexion positive (0 = neutral).
    """
    h = q_hip * _DEG
    k = q_knee * _DEG
    a = ankle_deg
    try:
        m_h = (
            math.exp(1.4655 - 0.0034 * k - 0.0750 * h)
            - math.exp(1.3403 - 0.0226 * k + 0.0305 * h)
            + 8.072
        )
        m_k = (
            math.exp(1.800 - 0.0460 * a - 0.0352 * k + 0.0217 * h)
            - math.exp(-3.971 - 0.0004 * a + 0.0495 * k - 0.0128 * h)
            - 4.820
            + math.exp(2.220 - 0.150 * k)
        )
    except (OverflowError, TypeError, ValueError):
        raise InputError(f'riener_edrich_moments: bad angle {q_hip!r}, {q_knee!r}') from None
    return m_h, m_k


def riener_edrich_moments_batch(q, ankle_deg=0.0):
    """Batch twin of :func:`riener_edrich_moments`: ``q`` (N, 2) rad -> (N, 2) N·m."""
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2 or not np.isfinite(q).all():
        raise InputError(f'riener_edrich_moments_batch: expected finite (N, 2), got {q.shape}')
    h = q[:, 0] * _DEG
    k = q[:, 1] * _DEG
    a = ankle_deg
    m_h = (
        np.exp(1.4655 - 0.0034 * k - 0.0750 * h) - np.exp(1.3403 - 0.0226 * k + 0.0305 * h) + 8.072
    )
    m_k = (
        np.exp(1.800 - 0.0460 * a - 0.0352 * k + 0.0217 * h)
        - np.exp(-3.971 - 0.0004 * a + 0.0495 * k - 0.0128 * h)
        - 4.820
        + np.exp(2.220 - 0.150 * k)
    )
    return np.column_stack((m_h, m_k))


@dataclass(frozen=True)
class PassiveJoints:
    """A subject's passive hip and knee: scaled Riener & Edrich curves plus damping.

    Attributes
    ----------
    hip_scale, knee_scale : float
        Multipliers of the published mean elastic moments (1 = the mean subject).
    hip_damping_nm_s_per_rad, knee_damping_nm_s_per_rad : float
        Viscous joint damping, N·m·s/rad.
    ankle_deg : float
        Fixed ankle angle of the foot in the orthosis, deg, plantar flexion positive.
    """

    hip_scale: float = 1.0
    knee_scale: float = 1.0
    hip_damping_nm_s_per_rad: float = 0.0
    knee_damping_nm_s_per_rad: float = 0.0
    ankle_deg: float = 0.0

    @classmethod
    def from_dict(cls, cfg, where='passive'):
        """Read the section; every key optional (defaults above), none unknown."""
        if not hasattr(cfg, 'get'):
            raise ConfigError(f'{where}: expected a mapping, got {type(cfg).__name__}')
        allowed = {
            'model',
            'hip_scale',
            'knee_scale',
            'hip_damping_nm_s_per_rad',
            'knee_damping_nm_s_per_rad',
            'ankle_deg',
        }
        unknown = sorted(str(k) for k in cfg if k not in allowed)
        if unknown:
            raise ConfigError(
                f'{where}.{unknown[0]}: unknown key (expected one of {", ".join(sorted(allowed))})'
            )
        model = cfg.get('model', 'riener_edrich_1999')
        if model != 'riener_edrich_1999':
            raise ConfigError(
                f'{where}.model: only riener_edrich_1999 is implemented, got {model!r}'
            )
        return cls(
            hip_scale=get_number(cfg, 'hip_scale', where, minimum=0.0, maximum=20.0, default=1.0),
            knee_scale=get_number(
                cfg, 'knee_scale', where, minimum=0.0, maximum=20.0, default=1.0
            ),
            hip_damping_nm_s_per_rad=get_number(
                cfg, 'hip_damping_nm_s_per_rad', where, minimum=0.0, maximum=100.0, default=0.0
            ),
            knee_damping_nm_s_per_rad=get_number(
                cfg, 'knee_damping_nm_s_per_rad', where, minimum=0.0, maximum=100.0, default=0.0
            ),
            ankle_deg=get_number(
                cfg, 'ankle_deg', where, minimum=-40.0, maximum=40.0, default=0.0
            ),
        )

    def to_dict(self):
        """The YAML section (inverse of :meth:`from_dict`)."""
        return {
            'model': 'riener_edrich_1999',
            'hip_scale': float(self.hip_scale),
            'knee_scale': float(self.knee_scale),
            'hip_damping_nm_s_per_rad': float(self.hip_damping_nm_s_per_rad),
            'knee_damping_nm_s_per_rad': float(self.knee_damping_nm_s_per_rad),
            'ankle_deg': float(self.ankle_deg),
        }

    def torques(self, q_hip, q_knee, qd_hip, qd_knee):
        """Passive joint torques on the leg ``(tau_hip, tau_knee)``, N·m, flexion positive."""
        m_h, m_k = riener_edrich_moments(q_hip, q_knee, self.ankle_deg)
        return (
            self.hip_scale * m_h - self.hip_damping_nm_s_per_rad * qd_hip,
            self.knee_scale * m_k - self.knee_damping_nm_s_per_rad * qd_knee,
        )

    def torques_batch(self, q, qd):
        """Batch twin of :meth:`torques`: (N, 2) rad, (N, 2) rad/s -> (N, 2) N·m."""
        m = riener_edrich_moments_batch(q, self.ankle_deg)
        qd = np.asarray(qd, dtype=float)
        m[:, 0] = self.hip_scale * m[:, 0] - self.hip_damping_nm_s_per_rad * qd[:, 0]
        m[:, 1] = self.knee_scale * m[:, 1] - self.knee_damping_nm_s_per_rad * qd[:, 1]
        return m
