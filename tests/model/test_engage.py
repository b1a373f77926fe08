"""The engage blend (model/engage.py): smooth from the posture at engagement onto the gait."""

import math

import numpy as np
import pytest

from airgait_control.model.engage import EngageBlend, smoothstep5
from airgait_control.model.inputs import Measured, Reference


def moving_reference(t):
    """A reference with rates and accelerations of its own: q = a sin(wt) + b."""
    w = 2.0 * math.pi / 2.0
    return Reference(
        0.3 * math.sin(w * t) + 0.1,
        0.5 * math.sin(w * t + 1.0) + 0.4,
        0.3 * w * math.cos(w * t),
        0.5 * w * math.cos(w * t + 1.0),
        -0.3 * w * w * math.sin(w * t),
        -0.5 * w * w * math.sin(w * t + 1.0),
    )


def run(blend, dt, n, t0=0.0):
    out = []
    for k in range(n):
        out.append(blend.reference(dt, moving_reference(t0 + k * dt)))
    return np.array(out)


def test_smoothstep_ends_and_derivatives():
    assert smoothstep5(0.0) == (0.0, 0.0, 0.0) and smoothstep5(1.0) == (1.0, 0.0, 0.0)
    assert smoothstep5(-1.0) == (0.0, 0.0, 0.0) and smoothstep5(2.0) == (1.0, 0.0, 0.0)
    assert smoothstep5(0.5)[0] == pytest.approx(0.5)
    h = 1e-6
    for u in (0.1, 0.37, 0.8):
        w, dw, ddw = smoothstep5(u)
        assert dw == pytest.approx((smoothstep5(u + h)[0] - smoothstep5(u - h)[0]) / (2 * h))
        assert ddw == pytest.approx(
            (smoothstep5(u + h)[1] - smoothstep5(u - h)[1]) / (2 * h), rel=1e-5
        )


def test_blend_starts_at_the_leg_and_ends_on_the_reference():
    blend = EngageBlend(0.35)
    ref0 = moving_reference(0.0)
    leg = Measured(ref0.q_hip_rad - 0.2, ref0.q_knee_rad + 0.3)
    blend.start(ref0, leg)
    # The largest error (0.3 rad at the knee) closed at 0.35 rad/s on average.
    assert blend.duration_s == pytest.approx(0.3 / 0.35)
    dt = 0.005
    out = run(blend, dt, 400)
    assert out[0, 0] == pytest.approx(leg.q_hip_rad) and out[0, 1] == pytest.approx(leg.q_knee_rad)
    assert out[0, 2:] == pytest.approx(np.zeros(4), abs=1e-12)
    # Past the duration the reference is passed through unchanged.
    n_end = int(math.ceil(blend.duration_s / dt)) + 1
    for k in range(n_end, 400):
        assert tuple(out[k]) == moving_reference(k * dt)
    assert not blend.active
    # Rates and accelerations are those of the blended position (central differences).
    q, qd = out[:, 0:2], out[:, 2:4]
    assert np.allclose((q[2:] - q[:-2]) / (2 * dt), qd[1:-1], atol=2e-3)
    # (The quintic's third derivative steps at the end, where one difference straddles it.)
    assert np.allclose((qd[2:] - qd[:-2]) / (2 * dt), out[1:-1, 4:6], atol=5e-2)
    # Continuous at the end: the last blended step is within one step's motion of the curve.
    ref_end = np.array(moving_reference((n_end - 1) * dt))
    assert np.abs(out[n_end - 1] - ref_end)[:2].max() < 0.01


def test_no_blend_when_on_the_curve_or_switched_off():
    ref = moving_reference(0.3)
    on_curve = Measured(ref.q_hip_rad + 0.001, ref.q_knee_rad)
    blend = EngageBlend(0.35)
    blend.start(ref, on_curve)
    assert not blend.active and blend.reference(0.005, ref) == ref
    off = EngageBlend(0.0)
    off.start(ref, Measured(ref.q_hip_rad + 0.5, ref.q_knee_rad))
    assert not off.active and off.reference(0.005, ref) == ref
    with pytest.raises(ValueError, match='rate_rad_per_s'):
        EngageBlend(float('nan'))
    with pytest.raises(ValueError, match='rate_rad_per_s'):
        EngageBlend(-1.0)


def test_the_blend_runs_on_elapsed_time_whatever_the_steps():
    # A late step (a stall) moves the blend on by the time it took, as on the live graph.
    ref = moving_reference(0.0)
    leg = Measured(ref.q_hip_rad - 0.3, ref.q_knee_rad)
    even, uneven = EngageBlend(0.35), EngageBlend(0.35)
    even.start(ref, leg)
    uneven.start(ref, leg)
    t, out_even = 0.0, None
    steps = [0.005, 0.005, 0.05, 0.005, 0.02, 0.005]
    uneven.reference(0.005, ref)
    even.reference(0.005, ref)
    for dt in steps:
        t += dt
        out_uneven = uneven.reference(dt, moving_reference(t))
    for _ in range(int(round(t / 0.005))):
        out_even = even.reference(0.005, moving_reference(t))
    assert out_uneven == pytest.approx(out_even, abs=1e-12)
    # A non-finite or negative step does not move it.
    before = uneven.reference(float('nan'), moving_reference(t))
    assert uneven.reference(-1.0, moving_reference(t)) == before


def test_a_short_error_blends_for_the_minimum_time_and_rate_zero_ends_a_blend():
    from airgait_control.model.engage import MIN_BLEND_S

    ref = moving_reference(0.0)
    blend = EngageBlend(0.35)
    blend.start(ref, Measured(ref.q_hip_rad - math.radians(0.6), ref.q_knee_rad))
    assert blend.active and blend.duration_s == MIN_BLEND_S
    blend.rate_rad_per_s = 0.0
    assert not blend.active and blend.reference(0.005, ref) == ref
