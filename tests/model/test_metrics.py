"""Tests for the tracking metrics against hand-made signals with known answers."""

import math

import numpy as np
import pytest

from airgait_common.errors import InputError
from airgait_control.model.gait_curves import sample_batch
from airgait_control.model.metrics import (
    peak_excursion_error_pct,
    rmse,
    time_shift,
    tracking_metrics,
)

FS = 1000.0  # Hz


def sine(t, delay=0.0, period=1.1, amp=1.0, offset=0.0):
    return offset + amp * np.sin(2 * np.pi * (t - delay) / period)


@pytest.fixture
def t4():
    return np.arange(0.0, 4.0, 1.0 / FS)


# -- time shift ---------------------------------------------------------------------------


@pytest.mark.parametrize('delay', [0.037, 0.0373, 0.0, 0.0005, 0.2487])
def test_time_shift_of_delayed_sine(t4, delay):
    # 37.3 ms is 37.3 samples: the sub-sample parabola has to find the 0.3.
    assert time_shift(t4, sine(t4), sine(t4, delay)) == pytest.approx(delay, abs=0.5e-3)


@pytest.mark.parametrize('delay', [0.0373, 0.0418, 0.0126])
def test_time_shift_is_sub_sample_at_200hz(delay):
    # 5 ms samples: only the parabolic refinement gets within 0.5 ms.
    t = np.arange(0.0, 6.0, 1.0 / 200.0)
    assert time_shift(t, sine(t), sine(t, delay)) == pytest.approx(delay, abs=0.5e-3)


def test_measured_leading_is_negative(t4):
    assert time_shift(t4, sine(t4), sine(t4, -0.0421)) == pytest.approx(-0.0421, abs=0.5e-3)


def test_time_shift_ignores_gain_and_offset(t4):
    shifted = sine(t4, 0.037, amp=0.6, offset=2.5)
    assert time_shift(t4, sine(t4), shifted) == pytest.approx(0.037, abs=0.5e-3)


def test_time_shift_resamples_non_uniform_time():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 4000))
    assert time_shift(t, sine(t), sine(t, 0.0373)) == pytest.approx(0.0373, abs=0.5e-3)


def test_time_shift_of_gait_curve_delayed_120ms():
    period = 2.0
    t = np.arange(0.0, 10.0, 1.0 / FS)
    ref = sample_batch(t / period, period).q
    meas = sample_batch((t - 0.120) / period, period).q
    for j in (0, 1):
        shift = time_shift(t, ref[:, j], meas[:, j], period_s=period)
        assert shift == pytest.approx(0.120, abs=1e-3)


def test_time_shift_with_noise_and_harmonics(t4):
    rng = np.random.default_rng(7)
    ref = sine(t4) + 0.3 * sine(t4, period=0.55)
    meas = sine(t4, 0.061) + 0.3 * sine(t4, 0.061, period=0.55) + rng.normal(0, 0.05, t4.size)
    assert time_shift(t4, ref, meas) == pytest.approx(0.061, abs=1e-3)


def test_time_shift_search_window(t4):
    # A 0.3 s lag lies outside a ±0.1 s window: the answer is pinned at the edge and
    # tracking_metrics flags it.
    assert time_shift(t4, sine(t4), sine(t4, 0.3), max_lag_s=0.1) == pytest.approx(0.1)
    ref = np.column_stack([sine(t4), sine(t4)])
    meas = np.column_stack([sine(t4, 0.3), sine(t4, 0.01)])
    m = tracking_metrics(t4, ref, meas, max_lag_s=0.1)
    assert m['hip']['time_shift_at_limit'] is True
    assert m['knee']['time_shift_at_limit'] is False


@pytest.mark.parametrize(
    'args, fragment',
    [
        ((np.arange(10.0), np.zeros(10), np.zeros(9)), 'differ in shape'),
        ((np.arange(5.0), np.arange(5.0), np.arange(5.0)), 'at least'),
        ((np.arange(20.0), np.r_[np.arange(19.0), np.nan], np.arange(20.0)), 'NaN'),
        (
            (np.r_[np.arange(10.0), 5.0, np.arange(11.0, 20.0)], np.arange(20.0), np.arange(20.0)),
            'strictly increasing',
        ),
        ((np.arange(20.0), np.zeros(20), np.arange(20.0), 3.0), 'constant'),
        ((np.arange(20.0), np.arange(20.0), np.arange(20.0)), 'shorter than one sample'),
        ((np.arange(30.0), np.arange(30.0), np.arange(30.0), -1.0), 'max_lag_s'),
    ],
)
def test_time_shift_errors(args, fragment):
    with pytest.raises(InputError, match=fragment):
        time_shift(*args)


# -- RMSE ---------------------------------------------------------------------------------


@pytest.mark.parametrize('c', [0.0, 0.03, -1.7])
def test_rmse_of_constant_offset(t4, c):
    assert rmse(sine(t4), sine(t4) + c) == pytest.approx(abs(c), abs=1e-12)


@pytest.mark.parametrize('ratio', [0.5, 0.8, 1.3])
def test_rmse_of_amplitude_ratio(ratio):
    # Whole periods, uniform samples: mean of sin² is exactly 1/2, so the RMSE of
    # sin vs ratio·sin is |1 - ratio|/√2 (times the amplitude).
    t = np.arange(0.0, 3.3, 1.0 / FS)  # three periods of 1.1 s
    a = 0.4
    expected = abs(1 - ratio) * a / math.sqrt(2)
    assert rmse(sine(t, amp=a), sine(t, amp=ratio * a)) == pytest.approx(expected, rel=1e-9)


def test_rmse_per_column():
    ref = np.zeros((100, 2))
    meas = np.column_stack([np.full(100, 2.0), np.full(100, -3.0)])
    np.testing.assert_allclose(rmse(ref, meas), [2.0, 3.0])


# -- peak excursion -----------------------------------------------------------------------


@pytest.mark.parametrize('scale, expected', [(0.9, -10.0), (1.2, 20.0), (1.0, 0.0)])
def test_peak_excursion_error_of_scaled_signal(t4, scale, expected):
    # An offset does not change the range; only the scale does.
    ref = sine(t4, amp=0.5, offset=0.3)
    meas = 0.3 + scale * (ref - 0.3) + 0.7
    assert peak_excursion_error_pct(ref, meas) == pytest.approx(expected, abs=1e-9)


def test_peak_excursion_error_by_hand():
    # range 4 vs range 3: (3 - 4)/4 = -25 %.
    assert peak_excursion_error_pct([0.0, 4.0, 1.0], [1.0, 2.0, 4.0]) == pytest.approx(-25.0)


def test_peak_excursion_error_constant_reference():
    with pytest.raises(InputError, match='constant'):
        peak_excursion_error_pct(np.ones(10), np.arange(10.0))


# -- tracking_metrics ---------------------------------------------------------------------


def test_tracking_metrics_on_known_signals():
    period = 2.0
    t = np.arange(0.0, 8.0, 1.0 / FS)
    ref = sample_batch(t / period, period).q
    # Hip: offset by 2° and delayed 50 ms; knee: scaled to 90 % about its mean.
    meas = np.empty_like(ref)
    meas[:, 0] = sample_batch((t - 0.05) / period, period).q[:, 0] + math.radians(2.0)
    mean_k = ref[:, 1].mean()
    meas[:, 1] = mean_k + 0.9 * (ref[:, 1] - mean_k)
    settle = 1.0
    m = tracking_metrics(t, ref, meas, settle_s=settle, period_s=period)
    n_discarded = int(np.count_nonzero(t < t[0] + settle))
    assert m['samples_discarded'] == n_discarded == 1000
    assert m['samples_used'] == t.size - n_discarded
    hip, knee = m['hip'], m['knee']
    assert hip['samples_discarded'] == knee['samples_discarded'] == n_discarded
    assert hip['time_shift_ms'] == pytest.approx(50.0, abs=1.0)
    assert knee['time_shift_ms'] == pytest.approx(0.0, abs=0.5)
    assert knee['peak_excursion_error_pct'] == pytest.approx(-10.0, abs=1e-6)
    assert hip['peak_excursion_error_pct'] == pytest.approx(0.0, abs=0.5)
    # Knee error is 0.1·(ref - mean): RMSE is 0.1 × the knee's standard deviation over
    # the same (post-settle) samples, and the max error 0.1 × its largest deviation.
    kept = ref[n_discarded:, 1]
    assert knee['rmse_deg'] == pytest.approx(
        math.degrees(0.1 * np.sqrt(np.mean((kept - mean_k) ** 2))), rel=1e-9
    )
    assert knee['max_abs_error_deg'] == pytest.approx(
        math.degrees(0.1 * np.max(np.abs(kept - mean_k))), rel=1e-9
    )
    assert hip['rmse_deg'] > 2.0  # offset plus the delay's error


def test_tracking_metrics_pure_offset_in_degrees(t4):
    ref = np.column_stack([sine(t4, amp=0.3), sine(t4, amp=0.5, offset=0.4)])
    meas = ref + np.radians([1.5, -0.5])
    m = tracking_metrics(t4, ref, meas)
    assert m['hip']['rmse_deg'] == pytest.approx(1.5, abs=1e-9)
    assert m['knee']['max_abs_error_deg'] == pytest.approx(0.5, abs=1e-9)
    assert m['samples_discarded'] == 0


def test_tracking_metrics_locked_joint_keeps_other_joint(t4):
    ref = np.column_stack([sine(t4), np.zeros_like(t4)])
    meas = np.column_stack([sine(t4, 0.02), np.zeros_like(t4)])
    m = tracking_metrics(t4, ref, meas)
    assert m['hip']['time_shift_ms'] == pytest.approx(20.0, abs=0.5)
    assert m['knee']['time_shift_ms'] is None
    assert m['knee']['peak_excursion_error_pct'] is None
    assert m['knee']['rmse_deg'] == 0.0


@pytest.mark.parametrize(
    'kind, fragment',
    [
        ('short_meas', 'has 3999 samples'),
        ('one_col', r'shape \(N, 2\)'),
        ('nan', 'NaN'),
        ('settle', 'leaves'),
        ('neg_settle', 'settle_s'),
    ],
)
def test_tracking_metrics_errors(t4, kind, fragment):
    ref = np.column_stack([sine(t4), sine(t4)])
    meas = ref.copy()
    settle = 0.0
    if kind == 'short_meas':
        meas = meas[:-1]
    elif kind == 'one_col':
        meas = meas[:, :1]
    elif kind == 'nan':
        meas[100, 1] = np.nan
    elif kind == 'settle':
        settle = 3.999
    elif kind == 'neg_settle':
        settle = -1.0
    with pytest.raises(InputError, match=fragment):
        tracking_metrics(t4, ref, meas, settle_s=settle)
