"""Tracking metrics: RMSE, time shift, peak-excursion error.

These are the numbers the paper reports for a walking trial (reference vs measured
joint excursion).  Inputs are SI (s, rad); ``tracking_metrics`` reports degrees and
milliseconds because that is how results are read and published.  Offline only: numpy
and scipy, no hot path.
"""

import math

import numpy as np
from scipy import signal

from airgait_common.conventions import JOINTS
from airgait_common.errors import InputError

#: Fewest samples a metric is computed from.
MIN_SAMPLES = 8

#: Default ±search window of ``time_shift`` when no period is given (s).
DEFAULT_MAX_LAG_S = 0.5

# Relative spread of the sample intervals above which the record is resampled.
_UNIFORM_RTOL = 1e-6


def rmse(reference, measured):
    """Root-mean-square error between two signals.

    Parameters
    ----------
    reference, measured : array_like, shape (N,) or (N, M)
        Same shape and unit.

    Returns
    -------
    float or ndarray
        A float for 1-D input, one value per column (shape (M,)) for 2-D input; in the
        unit of the inputs.

    Raises
    ------
    InputError
        If the shapes differ, a value is not finite, or N < 1.
    """
    ref, meas = _pair(reference, measured, min_samples=1)
    err = np.sqrt(np.mean((meas - ref) ** 2, axis=0))
    return float(err) if err.ndim == 0 else err


def peak_excursion_error_pct(reference, measured):
    """Relative error of the peak-to-peak excursion (%).

    ``(range(measured) - range(reference)) / range(reference) · 100`` with
    ``range = max - min``.  Positive: the measured joint swings through a larger
    range than asked (overshoot); negative: a smaller one (the leg falls short).

    Parameters
    ----------
    reference, measured : array_like, shape (N,) or (N, M)
        Same shape and unit.

    Returns
    -------
    float or ndarray
        Per column for 2-D input.

    Raises
    ------
    InputError
        If the shapes differ, a value is not finite, N < 2, or the reference is
        constant (its range is zero).
    """
    ref, meas = _pair(reference, measured, min_samples=2)
    r_ref = np.ptp(ref, axis=0)
    r_meas = np.ptp(meas, axis=0)
    if np.any(r_ref <= 0.0):
        raise InputError('peak_excursion_error_pct: the reference is constant (zero range)')
    pct = (r_meas - r_ref) / r_ref * 100.0
    return float(pct) if pct.ndim == 0 else pct


def time_shift(t, reference, measured, max_lag_s=None, period_s=None):
    """Lag of best cross-correlation between reference and measured (s).

    Positive: the measured signal lags (comes after) the reference, i.e.
    ``measured(t) ≈ reference(t - shift)``; negative: it leads.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s), strictly increasing.  A non-uniform record is resampled
        (linearly) to a uniform grid at the median sample interval.
    reference, measured : array_like, shape (N,)
        The two signals, same unit.
    max_lag_s : float, optional
        Lags are searched within ±max_lag_s (s).  Default half of ``period_s`` when
        given, else ``DEFAULT_MAX_LAG_S``.  Always capped at a quarter of the record so
        that every lag is scored on the same, large overlap.
    period_s : float, optional
        Gait period (s), only used for the default search window.

    Returns
    -------
    float
        The time shift (s), with sub-sample resolution.

    Raises
    ------
    InputError
        For mismatched lengths, non-finite values, non-increasing ``t``, fewer than
        ``MIN_SAMPLES`` samples, a constant signal, or a bad ``max_lag_s``.

    Notes
    -----
    Both signals are mean-removed and scored with the Pearson correlation between a
    fixed central window of the reference and the equally long window of the measured
    signal shifted by each lag.  Fixing the overlap avoids the bias toward zero lag
    that the shrinking overlap of a plain cross-correlation gives on a finite record.
    The peak is refined by a parabola through it and its two neighbours.  A peak on the
    edge of the search window is returned without refinement (see ``tracking_metrics``
    for the flag).
    """
    return _time_shift(t, reference, measured, max_lag_s, period_s)[0]


def tracking_metrics(t, reference, measured, settle_s=0.0, max_lag_s=None, period_s=None):
    """Per-joint tracking metrics of a trial.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s), strictly increasing.
    reference, measured : array_like, shape (N, 2)
        ``(hip, knee)`` reference and measured angles (rad), order as in
        ``conventions.JOINTS``.
    settle_s : float
        Samples with ``t < t[0] + settle_s`` (the start-up transient) are discarded
        before anything is computed (s), ≥ 0.
    max_lag_s, period_s : float, optional
        Passed to ``time_shift``.

    Returns
    -------
    dict
        ``{'hip': {...}, 'knee': {...}, 'settle_s': float, 'samples_used': int,
        'samples_discarded': int}``; each joint dict holds

        * ``rmse_deg`` : RMSE (deg);
        * ``time_shift_ms`` : time shift, positive when measured lags (ms), or None if
          it is undefined because a signal is constant;
        * ``time_shift_at_limit`` : True if the correlation peak sits on the edge of
          the search window (the true lag may be larger);
        * ``peak_excursion_error_pct`` : see ``peak_excursion_error_pct``, or None for
          a constant reference;
        * ``max_abs_error_deg`` : largest absolute error (deg);
        * ``samples_used``, ``samples_discarded`` : sample counts after/before the
          settle cut.

    Raises
    ------
    InputError
        For mismatched shapes, non-finite values, non-increasing ``t``, a bad
        ``settle_s``, or fewer than ``MIN_SAMPLES`` samples left after the settle cut.
    """
    t = _times(t)
    ref = _array(reference, 'reference')
    meas = _array(measured, 'measured')
    for name, arr in (('reference', ref), ('measured', meas)):
        if arr.ndim != 2 or arr.shape[1] != len(JOINTS):
            raise InputError(f'{name}: expected shape (N, {len(JOINTS)}), got {arr.shape}')
        if arr.shape[0] != t.shape[0]:
            raise InputError(f'{name}: has {arr.shape[0]} samples but t has {t.shape[0]}')
    settle_s = _finite_scalar(settle_s, 'settle_s')
    if settle_s < 0.0:
        raise InputError(f'settle_s: must be >= 0, got {settle_s!r}')
    keep = t >= t[0] + settle_s
    n_used = int(np.count_nonzero(keep))
    n_discarded = int(t.shape[0] - n_used)
    if n_used < MIN_SAMPLES:
        raise InputError(
            f'settle_s={settle_s} s leaves {n_used} samples, need at least {MIN_SAMPLES}'
        )
    t, ref, meas = t[keep], ref[keep], meas[keep]
    out = {'settle_s': settle_s, 'samples_used': n_used, 'samples_discarded': n_discarded}
    for j, name in enumerate(JOINTS):
        r, m = ref[:, j], meas[:, j]
        err = m - r
        joint = {
            'rmse_deg': math.degrees(float(np.sqrt(np.mean(err**2)))),
            'max_abs_error_deg': math.degrees(float(np.max(np.abs(err)))),
            'samples_used': n_used,
            'samples_discarded': n_discarded,
        }
        try:
            shift, at_limit = _time_shift(t, r, m, max_lag_s, period_s)
            joint['time_shift_ms'] = shift * 1e3
            joint['time_shift_at_limit'] = at_limit
        except _ConstantSignal:
            # A locked joint in a trial should not hide the other joint's numbers.
            joint['time_shift_ms'] = None
            joint['time_shift_at_limit'] = False
        try:
            joint['peak_excursion_error_pct'] = peak_excursion_error_pct(r, m)
        except InputError:
            joint['peak_excursion_error_pct'] = None
        out[name] = joint
    return out


class _ConstantSignal(InputError):
    """A signal has no variation, so its correlation (time shift) is undefined."""


def _time_shift(t, reference, measured, max_lag_s, period_s):
    t = _times(t)
    ref, meas = _pair(reference, measured, min_samples=MIN_SAMPLES)
    if ref.ndim != 1:
        raise InputError(f'time_shift: expected 1-D signals, got shape {ref.shape}')
    if ref.shape[0] != t.shape[0]:
        raise InputError(f'time_shift: signals have {ref.shape[0]} samples but t has {t.shape[0]}')
    if max_lag_s is None:
        if period_s is None:
            max_lag_s = DEFAULT_MAX_LAG_S
        else:
            period_s = _finite_scalar(period_s, 'period_s')
            if period_s <= 0.0:
                raise InputError(f'period_s: must be > 0, got {period_s!r}')
            max_lag_s = 0.5 * period_s
    max_lag_s = _finite_scalar(max_lag_s, 'max_lag_s')
    if max_lag_s <= 0.0:
        raise InputError(f'max_lag_s: must be > 0, got {max_lag_s!r}')

    dts = np.diff(t)
    dt = float(np.median(dts))
    if np.max(np.abs(dts - dt)) > _UNIFORM_RTOL * dt:
        n_grid = int(math.floor((t[-1] - t[0]) / dt)) + 1
        grid = t[0] + dt * np.arange(n_grid)
        ref = np.interp(grid, t, ref)
        meas = np.interp(grid, t, meas)
    n = ref.shape[0]
    ref = ref - ref.mean()
    meas = meas - meas.mean()

    lag_max = min(int(math.floor(max_lag_s / dt)), (n - 1) // 4)
    if lag_max < 1:
        raise InputError(
            f'time_shift: max_lag_s={max_lag_s} s is shorter than one sample '
            f'interval ({dt} s) or the record is too short'
        )
    n_win = n - 2 * lag_max
    r_win = ref[lag_max : lag_max + n_win]
    r_win = r_win - r_win.mean()
    r_energy = float(np.dot(r_win, r_win))
    # Sliding sums of the measured window for every lag -L … L.
    num = signal.correlate(meas, r_win, mode='valid')
    c1 = np.concatenate(([0.0], np.cumsum(meas)))
    c2 = np.concatenate(([0.0], np.cumsum(meas * meas)))
    s1 = c1[n_win:] - c1[:-n_win]
    s2 = c2[n_win:] - c2[:-n_win]
    m_energy = s2 - s1 * s1 / n_win
    scale = max(r_energy, float(np.max(s2)), 1e-300)
    if r_energy <= 1e-24 * scale or not np.all(m_energy > 1e-24 * scale):
        raise _ConstantSignal('time_shift: a signal is constant over the correlation window')
    rho = num / np.sqrt(r_energy * m_energy)
    i = int(np.argmax(rho))
    # rho index i is lag i - L samples: measured shifted later by (i - L) matches.
    delta = 0.0
    at_limit = i == 0 or i == rho.shape[0] - 1
    if not at_limit:
        y0, y1, y2 = rho[i - 1], rho[i], rho[i + 1]
        den = y0 - 2.0 * y1 + y2
        if den < 0.0:
            delta = 0.5 * (y0 - y2) / den
    return float((i - lag_max + delta) * dt), bool(at_limit)


def _array(x, name):
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f'{name}: not a numeric array ({exc})') from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f'{name}: contains NaN or inf')
    return arr


def _pair(reference, measured, min_samples):
    ref = _array(reference, 'reference')
    meas = _array(measured, 'measured')
    if ref.ndim not in (1, 2):
        raise InputError(f'reference: expected shape (N,) or (N, M), got {ref.shape}')
    if ref.shape != meas.shape:
        raise InputError(f'reference and measured differ in shape: {ref.shape} vs {meas.shape}')
    if ref.shape[0] < min_samples:
        raise InputError(f'need at least {min_samples} samples, got {ref.shape[0]}')
    return ref, meas


def _times(t):
    t = _array(t, 't')
    if t.ndim != 1:
        raise InputError(f't: expected a 1-D array, got shape {t.shape}')
    if t.shape[0] < MIN_SAMPLES:
        raise InputError(f't: need at least {MIN_SAMPLES} samples, got {t.shape[0]}')
    if not np.all(np.diff(t) > 0.0):
        raise InputError('t: must be strictly increasing')
    return t


def _finite_scalar(x, name):
    if isinstance(x, bool):
        raise InputError(f'{name}: expected a number, got {x!r}')
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise InputError(f'{name}: expected a number, got {x!r}') from None
    if not math.isfinite(x):
        raise InputError(f'{name}: must be finite, got {x!r}')
    return x
