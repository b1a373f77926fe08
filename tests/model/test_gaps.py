"""Gap bridging: the carried reference against the gait generator, the joint prediction."""

import math

import numpy as np
import pytest

from airgait_control.model.gait import GaitGenerator
from airgait_control.model.gait_curves import sample_batch
from airgait_control.model.gaps import (
    TAYLOR_CARRY_S,
    ReferenceCarrier,
    ReferencePoint,
    predict_angles,
)


def _point(sample):
    return ReferencePoint(
        sample.phase,
        sample.period_s,
        (sample.hip, sample.knee),
        (sample.hip_vel, sample.knee_vel),
        (sample.hip_acc, sample.knee_acc),
    )


@pytest.mark.parametrize('period_s', [1.0, 2.0, 5.0])
@pytest.mark.parametrize('amplitude', [0.6, 1.0, 1.3])
def test_steady_gait_is_carried_exactly_through_any_gap(period_s, amplitude):
    gen = GaitGenerator(period_s=period_s, amplitude_scale=amplitude, ramp_time_s=0.5)
    dt = 0.005
    for _ in range(int((0.5 + 1.2 * period_s) / dt)):  # past the ramp
        gen.step(dt)
    carrier = ReferenceCarrier()
    carrier.observe(_point(gen.sample()))
    assert carrier.on_curve and carrier.amplitude == pytest.approx(amplitude, rel=1e-9)
    for gap_s in (0.02, 0.05, 0.1, 0.25):
        truth = GaitGenerator(period_s=period_s, amplitude_scale=amplitude, ramp_time_s=0.5)
        for _ in range(int((0.5 + 1.2 * period_s) / dt)):
            truth.step(dt)
        true = _point(truth.step(gap_s))
        got = carrier.carry(gap_s)
        assert got.phase == pytest.approx(true.phase, abs=1e-9)
        np.testing.assert_allclose(got.q, true.q, atol=1e-9)
        np.testing.assert_allclose(got.qd, true.qd, atol=1e-8)
        np.testing.assert_allclose(got.qdd, true.qdd, atol=1e-6)


def test_start_ramp_is_not_the_curve_and_gets_only_a_short_taylor_carry():
    gen = GaitGenerator(period_s=1.0, ramp_time_s=2.0)
    for _ in range(100):  # 0.5 s into the 2 s ramp
        gen.step(0.005)
    carrier = ReferenceCarrier()
    first = _point(gen.sample())
    carrier.observe(first)
    assert not carrier.on_curve
    assert carrier.max_carry_s(0.25) == TAYLOR_CARRY_S
    got = carrier.carry(TAYLOR_CARRY_S)
    true = _point(gen.step(TAYLOR_CARRY_S))
    # Taylor over 20 ms of the ramp: well below a degree.
    assert max(abs(a - b) for a, b in zip(got.q, true.q, strict=True)) < math.radians(0.2)


def test_taylor_carry_is_what_limits_an_off_curve_gap():
    """Why TAYLOR_CARRY_S is short: the expansion's error on the 1 s gait, measured."""
    s = np.linspace(0.0, 1.0, 2000, endpoint=False)
    now = sample_batch(s, 1.0)
    errors = {}
    for h in (TAYLOR_CARRY_S, 0.05):
        later = sample_batch(s + h, 1.0)
        pred = now.q + now.qd * h + 0.5 * now.qdd * h * h
        errors[h] = math.degrees(np.abs(pred - later.q).max())
    assert errors[TAYLOR_CARRY_S] < 0.2 < 1.0 < errors[0.05]


def test_bad_samples_are_never_on_the_curve():
    carrier = ReferenceCarrier()
    for bad in (
        ReferencePoint(float('nan'), 1.0, (0.1, 0.2), (0, 0), (0, 0)),
        ReferencePoint(0.3, 0.0, (0.1, 0.2), (0, 0), (0, 0)),
        ReferencePoint(0.3, 1.0, (5.0, -3.0), (0, 0), (0, 0)),
    ):
        carrier.observe(bad)
        assert not carrier.on_curve


def test_prediction_keeps_the_tracking_error():
    q = predict_angles((0.10, 0.50), (0.12, 0.47), (0.30, 0.20))
    assert q == pytest.approx((0.28, 0.23))
