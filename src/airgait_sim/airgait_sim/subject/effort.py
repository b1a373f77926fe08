"""Voluntary effort: an assist or resist torque as a fraction of normal gait joint moments.

The normal-gait joint moments follow Winter's adult natural-cadence moment-of-force
curves (Winter D.A., "The Biomechanics and Motor Control of Human Gait", 2nd ed. 1991;
hip and knee moments, N·m/kg, extensor positive).  The curves here are periodic cubic
splines through key points with the published curves' features (early-stance extensor
peaks, push-off hip flexor peak, terminal-swing braking): :data:`HIP_KEYPOINTS` and
:data:`KNEE_KEYPOINTS`.  ASSUMPTION: the key-point values are approximate readings of
the published curves' shape (to about ±0.1 N·m/kg and a few % of the cycle), not
Winter's tabulated samples.

The subject adds ``fraction · m_body · M(phase)`` (flexion positive, so the extensor
moments of the table change sign): ``fraction > 0`` helps the normal pattern (assist),
``fraction < 0`` works against it (resist).  The phase is the gait reference's, as a
person on the treadmill keeps its rhythm; the effort blends in over ``ramp_s``.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from airgait_common.errors import ConfigError, get_number

#: (phase, moment N·m/kg, extensor positive): early-stance extensor peak, push-off
#: flexor peak, terminal-swing extensor braking of the thigh.
HIP_KEYPOINTS = (
    (0.00, 0.30),
    (0.08, 0.80),
    (0.20, 0.30),
    (0.32, 0.00),
    (0.45, -0.50),
    (0.53, -0.70),
    (0.62, -0.25),
    (0.72, -0.05),
    (0.85, 0.15),
    (0.94, 0.35),
)
#: Loading-response extensor peak, late-stance flexor and extensor, terminal-swing flexor
#: braking of the shank.
KNEE_KEYPOINTS = (
    (0.00, -0.05),
    (0.04, -0.20),
    (0.13, 0.60),
    (0.25, 0.20),
    (0.38, -0.20),
    (0.50, -0.10),
    (0.58, 0.15),
    (0.68, 0.00),
    (0.82, -0.05),
    (0.93, -0.30),
)


def _periodic(points):
    s = np.array([p[0] for p in points] + [1.0])
    m = np.array([p[1] for p in points] + [points[0][1]])
    return CubicSpline(s, m, bc_type='periodic')


_HIP = _periodic(HIP_KEYPOINTS)
_KNEE = _periodic(KNEE_KEYPOINTS)


def normal_gait_moments(phase):
    """Normal-gait moments ``(hip, knee)`` at a gait phase (N·m/kg, flexion positive)."""
    s = float(phase) % 1.0
    return -float(_HIP(s)), -float(_KNEE(s))


@dataclass(frozen=True)
class EffortParams:
    """``fraction`` of the normal-gait moments (assist > 0, resist < 0), ``ramp_s`` (s)."""

    fraction: float
    ramp_s: float = 2.0

    @classmethod
    def from_dict(cls, cfg, where='effort'):
        """Read the section."""
        allowed = {'enabled', 'fraction', 'ramp_s'}
        unknown = sorted(str(k) for k in cfg if k not in allowed)
        if unknown:
            raise ConfigError(
                f'{where}.{unknown[0]}: unknown key (expected one of {", ".join(sorted(allowed))})'
            )
        return cls(
            get_number(cfg, 'fraction', where, minimum=-1.0, maximum=1.0),
            get_number(cfg, 'ramp_s', where, minimum=0.0, maximum=60.0, default=2.0),
        )


class VoluntaryEffort:
    """The subject's effort torque, following the gait phase it is given."""

    def __init__(self, params, body_mass_kg):
        self.params = params
        self.body_mass_kg = float(body_mass_kg)
        self.reset()

    def reset(self):
        """No effort until the first phase arrives."""
        self._t = None
        self._tau = (0.0, 0.0)

    def update(self, t_s, phase):
        """Set the torque for plant time ``t_s`` (s) and gait ``phase`` (0..1)."""
        if not (math.isfinite(t_s) and math.isfinite(phase)):
            return
        if self._t is None:
            self._t = t_s
        p = self.params
        blend = 1.0 if p.ramp_s <= 0.0 else min(1.0, (t_s - self._t) / p.ramp_s)
        scale = p.fraction * self.body_mass_kg * blend
        mh, mk = normal_gait_moments(phase)
        self._tau = (scale * mh, scale * mk)

    @property
    def torques(self):
        """Effort torques ``(hip, knee)`` now, N·m, flexion positive."""
        return self._tau
