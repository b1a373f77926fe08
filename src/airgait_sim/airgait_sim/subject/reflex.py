"""Spasticity: a velocity-dependent stretch reflex of the hip and knee muscle groups.

Spasticity is "a motor disorder characterized by a velocity-dependent increase in tonic
stretch reflexes" (Lance 1980).  Each of the four groups (hip flexors, hip extensors,
knee extensors, knee flexors) is stretched by the opposite joint motion; once its
stretch velocity exceeds a threshold the group answers, after a reflex delay, with a
torque in its own direction proportional to the excess::

    v_stretch = -q̇_hip (hip flexors), +q̇_hip (hip extensors),
                +q̇_knee (knee extensors), -q̇_knee (knee flexors)
    tau_group(t) = gain · max(0, v_stretch(t - delay) - threshold)

so the reflex brakes fast motion in either direction and lets slow motion through (the
clinical catch of the modified Ashworth / Tardieu tests).  The joint rates are kept in a
ring buffer of whole plant steps; time enters as ``dt``.
"""

import math
from dataclasses import dataclass

from airgait_common.errors import ConfigError, InputError, get_number

#: Groups: (name, joint index, stretch sign, torque sign).
GROUPS = (
    ('hip_flexors', 0, -1.0, 1.0),
    ('hip_extensors', 0, 1.0, -1.0),
    ('knee_extensors', 1, 1.0, -1.0),
    ('knee_flexors', 1, -1.0, 1.0),
)


@dataclass(frozen=True)
class ReflexParams:
    """Stretch reflex settings (shared by the four groups).

    Attributes
    ----------
    threshold_rad_s : float
        Stretch velocity below which the reflex is silent, rad/s.
    gain_nm_s_per_rad : float
        Torque per rad/s of stretch velocity above the threshold, N·m·s/rad.
    delay_s : float
        Reflex latency, s.
    groups : tuple of str
        The spastic groups (default all four).
    """

    threshold_rad_s: float
    gain_nm_s_per_rad: float
    delay_s: float
    groups: tuple = tuple(g[0] for g in GROUPS)

    @classmethod
    def from_dict(cls, cfg, where='spasticity'):
        """Read the section: threshold, gain, delay and optional groups."""
        allowed = {'enabled', 'threshold_rad_s', 'gain_nm_s_per_rad', 'delay_s', 'groups'}
        unknown = sorted(str(k) for k in cfg if k not in allowed)
        if unknown:
            raise ConfigError(
                f'{where}.{unknown[0]}: unknown key (expected one of {", ".join(sorted(allowed))})'
            )
        names = tuple(g[0] for g in GROUPS)
        groups = tuple(cfg.get('groups', names))
        for g in groups:
            if g not in names:
                raise ConfigError(f'{where}.groups: unknown group {g!r} (expected {names})')
        return cls(
            get_number(cfg, 'threshold_rad_s', where, minimum=0.0, maximum=20.0),
            get_number(cfg, 'gain_nm_s_per_rad', where, minimum=0.0, maximum=200.0),
            get_number(cfg, 'delay_s', where, minimum=0.0, maximum=0.5),
            groups,
        )


class StretchReflex:
    """The reflex of :class:`ReflexParams`, advanced once per plant step of ``dt_s``."""

    def __init__(self, params, dt_s):
        self.params = params
        self._n = int(round(params.delay_s / dt_s))
        if abs(self._n * dt_s - params.delay_s) > 1e-9:
            raise ConfigError(
                f'spasticity.delay_s: {params.delay_s} s is not a whole number '
                f'of plant steps ({dt_s} s)'
            )
        self._groups = tuple(g for g in GROUPS if g[0] in params.groups)
        self.reset()

    def reset(self):
        """Forget the rate history (the subject at rest)."""
        self._buf = [(0.0, 0.0)] * (self._n + 1)
        self._i = 0
        self._tau = (0.0, 0.0)

    def advance(self, qd_hip, qd_knee):
        """Record the rates of this step; the torque then uses those ``delay`` ago."""
        if not (math.isfinite(qd_hip) and math.isfinite(qd_knee)):
            raise InputError('StretchReflex.advance: non-finite joint rate')
        self._buf[self._i] = (qd_hip, qd_knee)
        self._i = (self._i + 1) % len(self._buf)
        delayed = self._buf[self._i]  # the oldest entry: n steps ago
        p = self.params
        tau = [0.0, 0.0]
        for _, joint, stretch, sign in self._groups:
            excess = stretch * delayed[joint] - p.threshold_rad_s
            if excess > 0.0:
                tau[joint] += sign * p.gain_nm_s_per_rad * excess
        self._tau = (tau[0], tau[1])

    @property
    def torques(self):
        """Reflex torques ``(hip, knee)`` now, N·m, flexion positive."""
        return self._tau
