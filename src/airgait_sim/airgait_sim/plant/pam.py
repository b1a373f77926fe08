"""McKibben pneumatic artificial muscle (PAM) physics for the simulated leg.

This is the plant's own muscle law, deliberately *not* the controller's polynomial
fit (eq. 1 of the paper): the controller only ever sees this law through the
virtual characterization bench (:mod:`airgait_sim.plant.characterization`), exactly
as the real controller only sees the real muscle through its bench data.

Static force, Tondu & Lopez (2000)
----------------------------------
::

    F(P, ε) = π r0² P [a (1 − k ε)² − b],   a = 3 / tan²α0,   b = 1 / sin²α0

with ``r0`` the initial (rest) inner radius (m), ``α0`` the initial braid angle (rad),
``k ≥ 1`` Tondu's correction for the conical end caps (``k = 1`` gives the
Chou–Hannaford law), ``P`` the gauge pressure (Pa) and ``ε = (l_rest − l) / l_rest``
the contraction.  The bracket vanishes at the maximum contraction
``ε_max = (1 − sqrt(b / a)) / k = (1 − 1 / (√3 cos α0)) / k``.

Clamps, and why
---------------
* **Cannot push**: past ``ε_max`` the bracket is negative; a braided bladder cannot
  push, so the force is 0 there (and for ``P ≤ 0``).
* **Slack past rest length** (``ε < 0``): the law itself would give a *larger*
  force there (a stretched braid), but the AIRGAIT muscles are not used in negative
  contraction (paper §I: "we choose to not use the pneumatic muscle in the negative
  part of the contraction") and are modelled as mounted through a tether whose end
  stop only engages at the rest length, so the muscle goes slack and transmits
  **no force for ε < 0**.  This is a modelling choice of the plant, documented
  here and tested.
* **Hysteresis** (optional, off by default): braid-on-bladder friction makes the force
  lower while the muscle shortens and higher while it lengthens.  It is modelled as a
  smooth Coulomb-like term proportional to the static force,
  ``F = F_s (1 − h tanh(ε̇ / ε̇_s))`` with ``h`` = ``hysteresis_fraction`` and
  ``ε̇_s`` = ``hysteresis_rate_scale_per_s``; a static bench (``ε̇ = 0``) does not see it.

A per-muscle ``force_factor`` scales the result (model-mismatch knob, see
``mismatch`` in ``config/sim_plant_model.yaml``).
"""

import math
from dataclasses import dataclass, field

import numpy as np

from airgait_common.errors import ConfigError, InputError, check_number, get_number

__all__ = ['MusclePhysics', 'tondu_coefficients', 'tondu_force', 'max_contraction']

_PI = math.pi


def tondu_coefficients(braid_angle_rad):
    """Return Tondu–Lopez ``(a, b)`` for an initial braid angle.

    Parameters
    ----------
    braid_angle_rad : float
        Initial braid angle α0 (rad), strictly between 0 and π/2.

    Returns
    -------
    a, b : float
        ``a = 3 / tan²α0`` and ``b = 1 / sin²α0`` (dimensionless).
    """
    t = math.tan(braid_angle_rad)
    s = math.sin(braid_angle_rad)
    return 3.0 / (t * t), 1.0 / (s * s)


def tondu_force(pressure_pa, contraction, r0_m, braid_angle_rad, tondu_k):
    """Evaluate the bare Tondu–Lopez law, without any clamp.

    Parameters
    ----------
    pressure_pa : float
        Gauge pressure P (Pa).
    contraction : float
        Contraction ε (dimensionless, 0.1 = 10 %).
    r0_m : float
        Rest inner radius r0 (m).
    braid_angle_rad : float
        Initial braid angle α0 (rad).
    tondu_k : float
        End-effect correction k (dimensionless; 1 gives Chou–Hannaford).

    Returns
    -------
    float
        ``π r0² P [a (1 − k ε)² − b]`` (N); may be negative (the formula, not a muscle).
    """
    a, b = tondu_coefficients(braid_angle_rad)
    u = 1.0 - tondu_k * contraction
    return _PI * r0_m * r0_m * pressure_pa * (a * u * u - b)


def max_contraction(braid_angle_rad, tondu_k):
    """Return the contraction ε_max at which the Tondu–Lopez force vanishes (dimensionless)."""
    a, b = tondu_coefficients(braid_angle_rad)
    return (1.0 - math.sqrt(b / a)) / tondu_k


@dataclass(frozen=True)
class MusclePhysics:
    """Physical parameters of one McKibben muscle, and its force law.

    Parameters
    ----------
    r0_m : float
        Rest inner radius r0 (m).
    braid_angle_rad : float
        Initial braid angle α0 (rad), in (0, π/2); published arms use 20–23°.
    tondu_k : float
        Tondu's end-effect factor k (dimensionless, ≥ 1; published 1.1–1.25).
    hysteresis_fraction : float
        Relative force drop while shortening / rise while lengthening (0 disables).
    hysteresis_rate_scale_per_s : float
        Contraction rate ε̇ (1/s) at which the hysteresis term reaches tanh(1) of its size.
    force_factor : float
        Multiplier on the force (model-mismatch knob, 1 = nominal).
    """

    r0_m: float
    braid_angle_rad: float
    tondu_k: float
    hysteresis_fraction: float = 0.0
    hysteresis_rate_scale_per_s: float = 0.05
    force_factor: float = 1.0
    # Derived constants, filled in __post_init__ so the hot path does no trigonometry.
    area_m2: float = field(init=False, repr=False)
    a: float = field(init=False, repr=False)
    b: float = field(init=False, repr=False)
    max_contraction: float = field(init=False, repr=False)

    def __post_init__(self):
        for name in (
            'r0_m',
            'braid_angle_rad',
            'tondu_k',
            'hysteresis_fraction',
            'hysteresis_rate_scale_per_s',
            'force_factor',
        ):
            check_number(getattr(self, name), f'MusclePhysics.{name}', error=InputError)
        if self.r0_m <= 0.0:
            raise InputError(f'MusclePhysics.r0_m: must be > 0, got {self.r0_m!r}')
        if not 0.0 < self.braid_angle_rad < 0.5 * math.pi:
            raise InputError(
                'MusclePhysics.braid_angle_rad: must be in (0, pi/2), got '
                f'{self.braid_angle_rad!r}'
            )
        if self.tondu_k < 1.0:
            raise InputError(f'MusclePhysics.tondu_k: must be >= 1, got {self.tondu_k!r}')
        if not 0.0 <= self.hysteresis_fraction < 1.0:
            raise InputError(
                'MusclePhysics.hysteresis_fraction: must be in [0, 1), got '
                f'{self.hysteresis_fraction!r}'
            )
        if self.hysteresis_rate_scale_per_s <= 0.0:
            raise InputError('MusclePhysics.hysteresis_rate_scale_per_s: must be > 0')
        if self.force_factor < 0.0:
            raise InputError('MusclePhysics.force_factor: must be >= 0')
        a, b = tondu_coefficients(self.braid_angle_rad)
        if a <= b:
            # a > b  <=>  cos²α0 > 1/3  <=>  α0 < 54.7° (the neutral braid angle): below
            # it the muscle contracts under pressure.
            raise InputError(
                'MusclePhysics.braid_angle_rad: must be below the neutral '
                'angle 54.7 deg for the muscle to contract'
            )
        object.__setattr__(self, 'area_m2', _PI * self.r0_m * self.r0_m)
        object.__setattr__(self, 'a', a)
        object.__setattr__(self, 'b', b)
        object.__setattr__(self, 'max_contraction', (1.0 - math.sqrt(b / a)) / self.tondu_k)

    @classmethod
    def from_dict(cls, cfg, where='', *, force_factor=1.0):
        """Build from a config mapping with keys ``r0_m``, ``braid_angle_rad``, ``tondu_k``.

        Parameters
        ----------
        cfg : Mapping
            Keys ``r0_m`` (m), ``braid_angle_rad`` (rad), ``tondu_k``; optional
            ``hysteresis_fraction`` and ``hysteresis_rate_scale_per_s`` (1/s).
        where : str
            Dotted key path of ``cfg``, for error messages.
        force_factor : float
            Mismatch multiplier on the force.

        Raises
        ------
        ConfigError
            Naming the key path of a missing, unknown or out-of-range value.
        """
        allowed = {
            'r0_m',
            'braid_angle_rad',
            'tondu_k',
            'hysteresis_fraction',
            'hysteresis_rate_scale_per_s',
        }
        if not hasattr(cfg, 'get'):
            raise ConfigError(f'{where or "muscle"}: expected a mapping, got {type(cfg).__name__}')
        unknown = sorted(set(cfg) - allowed)
        if unknown:
            raise ConfigError(
                f'{where}.{unknown[0]}: unknown key (expected one of {sorted(allowed)})'
            )
        r0 = get_number(cfg, 'r0_m', where, positive=True, maximum=0.1)
        alpha = get_number(
            cfg, 'braid_angle_rad', where, positive=True, maximum=math.radians(54.0)
        )
        k = get_number(cfg, 'tondu_k', where, minimum=1.0, maximum=3.0)
        h = get_number(cfg, 'hysteresis_fraction', where, minimum=0.0, maximum=0.5, default=0.0)
        hs = get_number(cfg, 'hysteresis_rate_scale_per_s', where, positive=True, default=0.05)
        return cls(r0, alpha, k, h, hs, float(force_factor))

    def force(self, pressure_pa, contraction, contraction_rate_per_s=0.0):
        """Return the muscle's pulling force (N), never negative.

        Parameters
        ----------
        pressure_pa : float
            Gauge pressure P (Pa); ``P ≤ 0`` gives no force.
        contraction : float
            Contraction ε (dimensionless); ``ε < 0`` (longer than rest) is slack.
        contraction_rate_per_s : float
            ε̇ (1/s), > 0 while shortening; only used by the hysteresis term.

        Returns
        -------
        float
            Force (N), ``≥ 0``.

        Raises
        ------
        InputError
            If an input is not finite.
        """
        if not (
            math.isfinite(pressure_pa)
            and math.isfinite(contraction)
            and math.isfinite(contraction_rate_per_s)
        ):
            raise InputError(
                'MusclePhysics.force: inputs must be finite, got '
                f'{pressure_pa!r}, {contraction!r}, '
                f'{contraction_rate_per_s!r}'
            )
        if contraction < 0.0 or pressure_pa <= 0.0 or contraction >= self.max_contraction:
            return 0.0
        u = 1.0 - self.tondu_k * contraction
        f = self.area_m2 * pressure_pa * (self.a * u * u - self.b) * self.force_factor
        if self.hysteresis_fraction > 0.0:
            f *= 1.0 - self.hysteresis_fraction * math.tanh(
                contraction_rate_per_s / self.hysteresis_rate_scale_per_s
            )
        return f if f > 0.0 else 0.0

    def force_batch(self, pressure_pa, contraction, contraction_rate_per_s=0.0):
        """Vectorised twin of :meth:`force` over broadcastable arrays (Pa, -, 1/s) -> N."""
        p = np.asarray(pressure_pa, dtype=float)
        e = np.asarray(contraction, dtype=float)
        r = np.asarray(contraction_rate_per_s, dtype=float)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(e)) and np.all(np.isfinite(r))):
            raise InputError('MusclePhysics.force_batch: inputs must be finite')
        u = 1.0 - self.tondu_k * e
        f = self.area_m2 * p * (self.a * u * u - self.b) * self.force_factor
        if self.hysteresis_fraction > 0.0:
            f = f * (
                1.0 - self.hysteresis_fraction * np.tanh(r / self.hysteresis_rate_scale_per_s)
            )
        active = (e >= 0.0) & (p > 0.0) & (e < self.max_contraction)
        return np.where(active & (f > 0.0), f, 0.0)

    def scaled(self, force_factor):
        """Return a copy with ``force_factor`` replaced (mismatch knob)."""
        return MusclePhysics(
            self.r0_m,
            self.braid_angle_rad,
            self.tondu_k,
            self.hysteresis_fraction,
            self.hysteresis_rate_scale_per_s,
            float(force_factor),
        )

    def to_dict(self):
        """Return the configuration mapping this muscle was built from (SI units)."""
        return {
            'r0_m': self.r0_m,
            'braid_angle_rad': self.braid_angle_rad,
            'tondu_k': self.tondu_k,
            'hysteresis_fraction': self.hysteresis_fraction,
            'hysteresis_rate_scale_per_s': self.hysteresis_rate_scale_per_s,
        }
