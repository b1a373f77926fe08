"""Gait reference curves: Fourier joint curves of the phase and steady-gait sampling.

Default curves
--------------
Each joint follows a 6-harmonic Fourier series of the gait phase ``s`` (0 … 1, one
stride, 0 = heel strike), in degrees, flexion positive (see ``conventions.py``)::

    θ(s) = a0 + Σ_{k=1..6} [a_k cos(2πks) + b_k sin(2πks)]

* hip: 6-harmonic fit to the normal-gait keyframes of a lower-limb exoskeleton;
  range about -9.5° … +26.2°::

    a0 = 7.41
    a  = 9.59, -6.18, 0.29, -0.57, 0.00, -0.22
    b  = -10.94, 0.20, 1.44, -0.29, 0.35, -0.23

* knee: fit to the mean knee flexion curve of Schwartz, Rozumalski & Trost (2008),
  "The effect of walking speed on the gait of typically developing children",
  J. Biomech. 41(8):1639-1650; range about 3.9° … 60.6°, swing peak at 72 % of the
  cycle::

    a0 = 23.34
    a  = -1.98, -14.13, -0.62, -0.90, -0.60, 0.04
    b  = -18.90, 6.96, 4.52, 0.64, 0.74, 0.24

The coefficients are in degrees because that is how gait curves are published; every
value the code returns is SI (rad, rad/s, rad/s²).

:func:`sample_batch` evaluates the steady gait over many phases at once; the stateful
generator with its start ramp and smooth transitions is :mod:`airgait_control.model.gait`.
"""

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from airgait_common.conventions import HIP, KNEE
from airgait_common.errors import ConfigError, InputError, check_number

_TWO_PI = 2.0 * math.pi

#: Accepted gait period range (s).  Shorter than 0.5 s asks the muscles for more
#: bandwidth than they have; longer than 20 s is a standstill in practice.
PERIOD_MIN_S = 0.5
PERIOD_MAX_S = 20.0

#: Accepted amplitude scale range.  1.5 already takes the knee to about 91° flexion.
AMPLITUDE_MIN = 0.0
AMPLITUDE_MAX = 1.5


class FourierCurve:
    """A joint angle as a finite Fourier series of the gait phase.

    Parameters
    ----------
    a0_deg : float
        Mean value (deg).
    a_deg, b_deg : sequence of float
        Cosine and sine coefficients of harmonics 1 … n (deg); equal lengths, n ≥ 1.

    Raises
    ------
    ConfigError
        If a coefficient is not a finite number or the lengths differ.

    Notes
    -----
    ``value``/``d1``/``d2`` take a scalar phase and return rad, rad per unit phase and
    rad per unit phase squared; ``evaluate`` returns all three at once for the hot path
    and ``evaluate_batch`` is its numpy twin over an array of phases.
    """

    def __init__(self, a0_deg, a_deg, b_deg, *, where='curve'):
        a0 = _coeff(a0_deg, f'{where}.a0_deg')
        a = _coeff_list(a_deg, f'{where}.a_deg')
        b = _coeff_list(b_deg, f'{where}.b_deg')
        if len(a) != len(b):
            raise ConfigError(
                f'{where}: a_deg and b_deg must have the same length, got {len(a)} and {len(b)}'
            )
        self.a0_deg = a0
        self.a_deg = tuple(a)
        self.b_deg = tuple(b)
        # Radians once here so the hot path multiplies nothing extra.
        self._a0 = math.radians(a0)
        self._a = tuple(math.radians(x) for x in a)
        self._b = tuple(math.radians(x) for x in b)
        self._n = len(a)
        self._k = np.arange(1, self._n + 1, dtype=float)
        self._a_arr = np.array(self._a)
        self._b_arr = np.array(self._b)

    @classmethod
    def from_dict(cls, cfg, where='curve'):
        """Build a curve from a config mapping with keys ``a0_deg``, ``a_deg``, ``b_deg``.

        Parameters
        ----------
        cfg : Mapping
            The curve section.
        where : str
            Dotted path of the section, used in error messages.

        Raises
        ------
        ConfigError
            Naming the key path of a missing or malformed entry.
        """
        if not isinstance(cfg, Mapping):
            raise ConfigError(f'{where}: expected a mapping, got {type(cfg).__name__}')
        for key in ('a0_deg', 'a_deg', 'b_deg'):
            if key not in cfg:
                raise ConfigError(f'{where}.{key}: missing (required)')
        return cls(cfg['a0_deg'], cfg['a_deg'], cfg['b_deg'], where=where)

    def to_dict(self):
        """Return the coefficients as a config mapping (deg), the inverse of ``from_dict``."""
        return {'a0_deg': self.a0_deg, 'a_deg': list(self.a_deg), 'b_deg': list(self.b_deg)}

    @property
    def n_harmonics(self):
        """Number of harmonics ``n``."""
        return self._n

    def evaluate(self, s):
        """Return value (rad), first and second phase derivative (rad, rad) at phase ``s``.

        Parameters
        ----------
        s : float
            Gait phase (cycles); any real value, the curve is 1-periodic.

        Returns
        -------
        tuple of float
            ``(θ, dθ/ds, d²θ/ds²)``.
        """
        c1 = math.cos(_TWO_PI * s)
        s1 = math.sin(_TWO_PI * s)
        ck, sk = c1, s1
        v = self._a0
        d1 = 0.0
        d2 = 0.0
        a = self._a
        b = self._b
        for i in range(self._n):
            k = i + 1
            w = _TWO_PI * k
            ak, bk = a[i], b[i]
            osc = ak * ck + bk * sk
            v += osc
            d1 += w * (bk * ck - ak * sk)
            d2 -= w * w * osc
            # Angle-addition recurrence: one cos/sin pair per call instead of n.
            ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
        return v, d1, d2

    def value(self, s):
        """Angle θ(s) (rad) at phase ``s``."""
        return self.evaluate(s)[0]

    def d1(self, s):
        """First derivative dθ/ds (rad per unit phase) at phase ``s``."""
        return self.evaluate(s)[1]

    def d2(self, s):
        """Second derivative d²θ/ds² (rad per unit phase squared) at phase ``s``."""
        return self.evaluate(s)[2]

    def evaluate_batch(self, s):
        """Numpy twin of ``evaluate``.

        Parameters
        ----------
        s : array_like
            Gait phases (cycles), any shape.

        Returns
        -------
        tuple of ndarray
            ``(θ, dθ/ds, d²θ/ds²)`` (rad, rad, rad), each shaped like ``s``.
        """
        s = np.asarray(s, dtype=float)
        arg = _TWO_PI * s[..., None] * self._k
        c = np.cos(arg)
        sn = np.sin(arg)
        w = _TWO_PI * self._k
        osc = self._a_arr * c + self._b_arr * sn
        v = self._a0 + osc.sum(axis=-1)
        d1 = (w * (self._b_arr * c - self._a_arr * sn)).sum(axis=-1)
        d2 = -(w * w * osc).sum(axis=-1)
        return v, d1, d2

    def __repr__(self):
        return (
            f'FourierCurve(a0_deg={self.a0_deg!r}, a_deg={list(self.a_deg)!r}, '
            f'b_deg={list(self.b_deg)!r})'
        )


def _coeff(x, path):
    return check_number(x, path, unit='deg')


def _coeff_list(xs, path):
    if isinstance(xs, (str, bytes, Mapping)) or not hasattr(xs, '__len__'):
        raise ConfigError(f'{path}: expected a list of numbers (deg), got {xs!r}')
    if len(xs) < 1:
        raise ConfigError(f'{path}: needs at least one harmonic')
    return [_coeff(x, f'{path}[{i}]') for i, x in enumerate(xs)]


DEFAULT_HIP = FourierCurve(
    7.41,
    (9.59, -6.18, 0.29, -0.57, 0.00, -0.22),
    (-10.94, 0.20, 1.44, -0.29, 0.35, -0.23),
    where='gait.hip',
)
DEFAULT_KNEE = FourierCurve(
    23.34,
    (-1.98, -14.13, -0.62, -0.90, -0.60, 0.04),
    (-18.90, 6.96, 4.52, 0.64, 0.74, 0.24),
    where='gait.knee',
)


class GaitBatch(NamedTuple):
    """Steady-gait reference over N phases (numpy arrays, SI).

    Attributes
    ----------
    phase : ndarray, shape (N,)
        Gait phase wrapped to [0, 1).
    q : ndarray, shape (N, 2)
        ``(hip, knee)`` angles (rad).
    qd : ndarray, shape (N, 2)
        Velocities (rad/s).
    qdd : ndarray, shape (N, 2)
        Accelerations (rad/s²).
    """

    phase: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


def sample_batch(phase, period_s, amplitude_scale=1.0, hip=DEFAULT_HIP, knee=DEFAULT_KNEE):
    """Steady-gait reference (no ramp, constant period and amplitude) at given phases.

    The batch twin of ``GaitGenerator.step`` once the start ramp and any transition
    have finished.

    Parameters
    ----------
    phase : array_like, shape (N,)
        Gait phases (cycles); wrapped to [0, 1) in the output.
    period_s : float
        Gait period T (s).
    amplitude_scale : float
        Scale about the upright zero pose.
    hip, knee : FourierCurve
        Joint curves.

    Returns
    -------
    GaitBatch
        ``q`` (rad), ``qd = θ'(s)·A/T`` (rad/s), ``qdd = θ''(s)·A/T²`` (rad/s²), each (N, 2).

    Raises
    ------
    InputError
        If ``phase`` is not finite or ``period_s``/``amplitude_scale`` is out of range.
    """
    phase = np.atleast_1d(np.asarray(phase, dtype=float))
    if phase.ndim != 1:
        raise InputError(f'phase: expected a 1-D array, got shape {phase.shape}')
    if not np.all(np.isfinite(phase)):
        raise InputError('phase: contains NaN or inf')
    period_s = _check_input(period_s, 'period_s', PERIOD_MIN_S, PERIOD_MAX_S)
    amp = _check_input(amplitude_scale, 'amplitude_scale', AMPLITUDE_MIN, AMPLITUDE_MAX)
    rate = 1.0 / period_s
    n = phase.shape[0]
    q = np.empty((n, 2))
    qd = np.empty((n, 2))
    qdd = np.empty((n, 2))
    for j, curve in ((HIP, hip), (KNEE, knee)):
        th, th_s, th_ss = curve.evaluate_batch(phase)
        q[:, j] = amp * th
        qd[:, j] = amp * th_s * rate
        qdd[:, j] = amp * th_ss * rate * rate
    wrapped = phase - np.floor(phase)
    wrapped[wrapped >= 1.0] = 0.0
    return GaitBatch(wrapped, q, qd, qdd)


def _check_input(x, name, minimum=None, maximum=None):
    return check_number(x, name, minimum=minimum, maximum=maximum, error=InputError)
