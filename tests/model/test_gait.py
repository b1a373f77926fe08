"""Tests for the gait reference: Fourier curves and the stateful generator."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from airgait_common.errors import ConfigError, InputError
from airgait_control.model.gait import GaitGenerator, GaitSample
from airgait_control.model.gait_curves import (
    DEFAULT_HIP,
    DEFAULT_KNEE,
    PERIOD_MAX_S,
    FourierCurve,
    sample_batch,
)

HIP_A0 = 7.41
HIP_A = (9.59, -6.18, 0.29, -0.57, 0.00, -0.22)
HIP_B = (-10.94, 0.20, 1.44, -0.29, 0.35, -0.23)
KNEE_A0 = 23.34
KNEE_A = (-1.98, -14.13, -0.62, -0.90, -0.60, 0.04)
KNEE_B = (-18.90, 6.96, 4.52, 0.64, 0.74, 0.24)


# -- helpers ------------------------------------------------------------------------------


def run(gen, dt, n, events=None):
    """Step ``gen`` n times; ``events`` maps step index -> callable(gen) run before it.

    Returns time, q (n+1, 2), qd, qdd and phase arrays, row 0 being ``gen.sample()``.
    """
    events = events or {}
    rows = [gen.sample()]
    for i in range(n):
        if i in events:
            events[i](gen)
        rows.append(gen.step(dt))
    arr = np.array(rows, dtype=float)
    t = dt * np.arange(n + 1)
    return t, arr[:, 2:4], arr[:, 4:6], arr[:, 6:8], arr[:, 0]


def assert_derivatives_match(dt, q, qd, qdd, rel=2e-3):
    """Central differences of the generator's own output vs its analytic derivatives."""
    fd_v = (q[2:] - q[:-2]) / (2.0 * dt)
    fd_a = (q[2:] - 2.0 * q[1:-1] + q[:-2]) / (dt * dt)
    err_v = np.max(np.abs(fd_v - qd[1:-1]))
    err_a = np.max(np.abs(fd_a - qdd[1:-1]))
    assert err_v <= rel * max(np.max(np.abs(qd)), 1e-3), err_v
    assert err_a <= rel * max(np.max(np.abs(qdd)), 1e-3), err_a


def max_step_change(x):
    return np.max(np.abs(np.diff(x, axis=0)))


# -- Fourier curves -----------------------------------------------------------------------


def test_value_at_heel_strike_is_a0_plus_cosine_sum():
    # cos(0) = 1, sin(0) = 0 for every harmonic.
    assert DEFAULT_HIP.value(0.0) == pytest.approx(math.radians(HIP_A0 + sum(HIP_A)), abs=1e-12)
    assert DEFAULT_KNEE.value(0.0) == pytest.approx(math.radians(KNEE_A0 + sum(KNEE_A)), abs=1e-12)
    assert math.degrees(DEFAULT_HIP.value(0.0)) == pytest.approx(10.32, abs=1e-9)
    assert math.degrees(DEFAULT_KNEE.value(0.0)) == pytest.approx(5.15, abs=1e-9)


def test_value_at_quarter_phase_by_hand():
    # At s = 1/4: cos(kπ/2) = 0,-1,0,1,0,-1 and sin(kπ/2) = 1,0,-1,0,1,0 for k = 1..6.
    for curve, a0, a, b in (
        (DEFAULT_HIP, HIP_A0, HIP_A, HIP_B),
        (DEFAULT_KNEE, KNEE_A0, KNEE_A, KNEE_B),
    ):
        by_hand = a0 - a[1] + a[3] - a[5] + b[0] - b[2] + b[4]
        assert curve.value(0.25) == pytest.approx(math.radians(by_hand), abs=1e-12)


def test_curve_is_one_periodic():
    for s in (0.0, 0.13, 0.5, 0.97):
        assert DEFAULT_KNEE.value(s + 3.0) == pytest.approx(DEFAULT_KNEE.value(s), abs=1e-12)
        assert DEFAULT_KNEE.value(s - 1.0) == pytest.approx(DEFAULT_KNEE.value(s), abs=1e-12)


def test_phase_derivatives_match_finite_differences():
    h = 1e-5
    for curve in (DEFAULT_HIP, DEFAULT_KNEE):
        for s in np.linspace(0.0, 1.0, 37):
            fd1 = (curve.value(s + h) - curve.value(s - h)) / (2 * h)
            fd2 = (curve.d1(s + h) - curve.d1(s - h)) / (2 * h)
            assert curve.d1(s) == pytest.approx(fd1, abs=1e-6)
            assert curve.d2(s) == pytest.approx(fd2, abs=1e-4)


def test_batch_twin_matches_scalar():
    s = np.linspace(-0.5, 2.5, 301)
    for curve in (DEFAULT_HIP, DEFAULT_KNEE):
        v, d1, d2 = curve.evaluate_batch(s)
        scalar = np.array([curve.evaluate(x) for x in s])
        np.testing.assert_allclose(v, scalar[:, 0], atol=1e-12)
        np.testing.assert_allclose(d1, scalar[:, 1], atol=1e-10)
        np.testing.assert_allclose(d2, scalar[:, 2], atol=1e-8)


def test_default_hip_range():
    v = np.degrees(DEFAULT_HIP.evaluate_batch(np.linspace(0, 1, 20001))[0])
    assert v.min() == pytest.approx(-9.5, abs=0.1)
    assert v.max() == pytest.approx(26.2, abs=0.1)


def test_default_knee_range_and_swing_peak():
    s = np.linspace(0, 1, 20001)
    v = np.degrees(DEFAULT_KNEE.evaluate_batch(s)[0])
    assert v.min() == pytest.approx(3.9, abs=0.1)
    assert v.max() == pytest.approx(60.6, abs=0.1)
    assert s[np.argmax(v)] == pytest.approx(0.72, abs=0.01)


def test_from_dict_round_trip_and_single_harmonic():
    c = FourierCurve.from_dict({'a0_deg': 10, 'a_deg': [5.0], 'b_deg': [0.0]})
    assert math.degrees(c.value(0.0)) == pytest.approx(15.0)
    assert math.degrees(c.value(0.5)) == pytest.approx(5.0)
    # d²θ/ds² of 5° cos(2πs) at s = 0 is -(2π)²·5°.
    assert c.d2(0.0) == pytest.approx(-((2 * math.pi) ** 2) * math.radians(5.0))
    again = FourierCurve.from_dict(DEFAULT_KNEE.to_dict())
    assert again.value(0.3) == DEFAULT_KNEE.value(0.3)


@pytest.mark.parametrize(
    'cfg, fragment',
    [
        ({'a_deg': [1.0], 'b_deg': [1.0]}, 'gait.hip.a0_deg: missing'),
        ({'a0_deg': 1.0, 'a_deg': [1.0, 2.0], 'b_deg': [1.0]}, 'same length'),
        (
            {'a0_deg': 1.0, 'a_deg': [1.0, float('nan')], 'b_deg': [1.0, 2.0]},
            'gait.hip.a_deg[1]: must be finite',
        ),
        ({'a0_deg': 'x', 'a_deg': [1.0], 'b_deg': [1.0]}, 'gait.hip.a0_deg: expected a number'),
        ({'a0_deg': 1.0, 'a_deg': [], 'b_deg': []}, 'at least one harmonic'),
        ({'a0_deg': 1.0, 'a_deg': 3.0, 'b_deg': [1.0]}, 'expected a list'),
        ([1, 2, 3], 'expected a mapping'),
    ],
)
def test_from_dict_errors_name_the_key(cfg, fragment):
    with pytest.raises(ConfigError, match=fragment.replace('[', r'\[').replace(']', r'\]')):
        FourierCurve.from_dict(cfg, 'gait.hip')


# -- generator: start ramp ----------------------------------------------------------------


def test_starts_exactly_at_standing_with_zero_rates():
    gen = GaitGenerator()
    s = gen.sample()
    assert isinstance(s, GaitSample)
    assert (s.hip, s.knee, s.hip_vel, s.knee_vel, s.hip_acc, s.knee_acc) == (0.0,) * 6
    assert s.phase == 0.0 and s.period_s == 2.0
    assert all(type(x) is float for x in s)


def test_starts_at_custom_pose_and_first_step_is_tiny():
    gen = GaitGenerator(start_pose=(0.1, 0.2), ramp_time_s=1.5)
    s0 = gen.sample()
    assert (s0.hip, s0.knee) == (0.1, 0.2)
    assert (s0.hip_vel, s0.knee_vel, s0.hip_acc, s0.knee_acc) == (0.0,) * 4
    s1 = gen.step(0.001)
    # Quintic smoothstep: w(u) ≈ 10 u³, so after 1 ms of a 1.5 s ramp the pose moved
    # by ~3e-9 of the gap.
    assert abs(s1.hip - 0.1) < 1e-8 and abs(s1.knee - 0.2) < 1e-8


def test_ramp_follows_quintic_smoothstep_blend():
    gen = GaitGenerator(ramp_time_s=2.0)
    t, q, _, _, phase = run(gen, 0.001, 3000)
    for i in (250, 1000, 1700):
        u = t[i] / 2.0
        w = u**3 * (10 - 15 * u + 6 * u * u)
        assert q[i, 0] == pytest.approx(w * DEFAULT_HIP.value(phase[i]), abs=1e-12)
        assert q[i, 1] == pytest.approx(w * DEFAULT_KNEE.value(phase[i]), abs=1e-12)


def test_derivatives_are_analytic_during_ramp():
    dt = 2e-4
    t, q, qd, qdd, _ = run(GaitGenerator(period_s=1.5, start_pose=(0.05, 0.3)), dt, 10000)
    assert_derivatives_match(dt, q, qd, qdd)


def test_steady_state_matches_fourier_curve_and_batch():
    gen = GaitGenerator(period_s=1.6, ramp_time_s=1.0)
    _, q, qd, qdd, phase = run(gen, 0.001, 4000)
    after = slice(1001, None)  # strictly after the 1.0 s ramp
    batch = sample_batch(phase[after], 1.6)
    np.testing.assert_allclose(q[after], batch.q, atol=1e-12)
    np.testing.assert_allclose(qd[after], batch.qd, atol=1e-10)
    np.testing.assert_allclose(qdd[after], batch.qdd, atol=1e-8)
    # And against the curve itself (the batch twin could share a bug).
    for i in (1500, 2500, 3999):
        assert q[i, 0] == pytest.approx(DEFAULT_HIP.value(phase[i]), abs=1e-12)
        assert qd[i, 1] == pytest.approx(DEFAULT_KNEE.d1(phase[i]) / 1.6, abs=1e-10)
        assert qdd[i, 1] == pytest.approx(DEFAULT_KNEE.d2(phase[i]) / 1.6**2, abs=1e-8)


def test_derivatives_are_analytic_in_steady_state():
    dt = 2e-4
    gen = GaitGenerator(period_s=1.0, ramp_time_s=0.5)
    run(gen, 0.001, 600)
    _, q, qd, qdd, _ = run(gen, dt, 6000)
    assert_derivatives_match(dt, q, qd, qdd)


# -- generator: phase ---------------------------------------------------------------------


def test_phase_wraps_and_advances_at_rate():
    gen = GaitGenerator(period_s=0.5)
    dt = 0.001
    _, _, _, _, phase = run(gen, dt, 10000)
    assert np.all(phase >= 0.0) and np.all(phase < 1.0)
    unwrapped = np.unwrap(phase, period=1.0)
    np.testing.assert_allclose(np.diff(unwrapped), dt / 0.5, atol=1e-9)
    assert unwrapped[-1] == pytest.approx(20.0, abs=1e-6)  # 10 s / 0.5 s strides


def test_start_phase():
    gen = GaitGenerator(start_phase=0.6)
    assert gen.phase == 0.6
    gen.step(0.01)
    assert gen.phase == pytest.approx(0.605)


# -- generator: period and amplitude changes ----------------------------------------------


def test_period_change_mid_cycle_keeps_phase_and_derivatives_consistent():
    dt = 2e-4
    gen = GaitGenerator(period_s=2.0, ramp_time_s=1.0, smoothing_time_s=0.8)
    change = int(2.7 / dt)  # mid-cycle (phase 0.35)
    t, q, qd, qdd, phase = run(
        gen, dt, int(5.0 / dt), events={change: lambda g: g.set_period(1.0)}
    )
    assert_derivatives_match(dt, q, qd, qdd)
    inc = np.diff(np.unwrap(phase, period=1.0))
    # Phase rate moves monotonically from 1/2 to 1 per s: never a jump or a step back.
    assert np.all(inc > 0.0) and inc.max() <= dt * 1.0 + 1e-12
    assert inc[change - 5] == pytest.approx(dt / 2.0, rel=1e-9)
    assert gen.period_s == pytest.approx(1.0) and gen.target_period_s == 1.0


def _period_change_run(dt):
    gen = GaitGenerator(period_s=2.0, ramp_time_s=1.0, smoothing_time_s=0.5)
    change = round(2.7 / dt)
    return run(gen, dt, round(4.0 / dt), events={change: lambda g: g.set_period(1.0)})


def steady_bounds(period_s, margin=1.5):
    """Largest |q̇|, |q̈| and jerk of the steady gait at ``period_s``, times ``margin``."""
    s = np.linspace(0.0, 1.0, 20001)
    b = sample_batch(s, period_s)
    jerk = np.abs(np.diff(b.qdd, axis=0)).max() / (period_s * (s[1] - s[0]))
    return (margin * np.abs(b.qd).max(), margin * np.abs(b.qdd).max(), margin * jerk)


def test_continuity_with_1ms_steps_across_period_change():
    dt = 0.001
    _, q, qd, qdd, _ = _period_change_run(dt)
    # Mean-value bounds: a step can only change q by dt·max|q̇| (plus curvature); a jump
    # in the reference breaks this.
    qd_max = np.maximum(np.abs(qd[1:]), np.abs(qd[:-1]))
    assert np.all(np.abs(np.diff(q, axis=0)) <= dt * qd_max + dt * dt * np.abs(qdd).max())
    # Nothing changes faster than the steady gait at the new, faster period (1 s) does,
    # with margin for the transition's own phase acceleration.
    v_max, a_max, j_max = steady_bounds(1.0)
    assert max_step_change(q) <= dt * v_max
    assert max_step_change(qd) <= dt * a_max
    assert max_step_change(qdd) <= dt * j_max


def test_acceleration_has_no_jump_across_period_change():
    # For a continuous q̈ the largest step-to-step change shrinks with dt; a jump
    # (e.g. a first-order filter on the phase rate) would not shrink.
    big = max_step_change(_period_change_run(1e-3)[3])
    small = max_step_change(_period_change_run(1e-4)[3])
    assert small < 0.2 * big


@pytest.mark.parametrize(
    'command',
    [
        None,  # the start ramp alone
        lambda g: g.set_amplitude(0.4),
        lambda g: g.stop(),
        lambda g: g.set_period(0.7),
    ],
)
def test_acceleration_has_no_jump(command):
    def worst(dt):
        gen = GaitGenerator(ramp_time_s=0.7, smoothing_time_s=0.5)
        events = {} if command is None else {round(0.5 / dt): command}
        _, _, _, qdd, _ = run(gen, dt, round(1.5 / dt), events=events)
        return max_step_change(qdd)

    assert worst(1e-4) < 0.2 * worst(1e-3)


def test_continuity_with_1ms_steps_during_start_ramp():
    dt = 0.001
    _, q, qd, qdd, _ = run(GaitGenerator(period_s=1.0, start_pose=(0.2, 0.1)), dt, 1500)
    qd_max = np.maximum(np.abs(qd[1:]), np.abs(qd[:-1]))
    assert np.all(np.abs(np.diff(q, axis=0)) <= dt * qd_max + dt * dt * np.abs(qdd).max())
    v_max, a_max, j_max = steady_bounds(1.0)
    assert max_step_change(q) <= dt * v_max
    assert max_step_change(qd) <= dt * a_max
    assert max_step_change(qdd) <= dt * j_max


def test_amplitude_change_is_smooth_and_settles():
    dt = 2e-4
    gen = GaitGenerator(period_s=1.2, ramp_time_s=0.6, smoothing_time_s=0.7)
    _, q, qd, qdd, phase = run(
        gen, dt, int(3.0 / dt), events={int(1.0 / dt): lambda g: g.set_amplitude(0.5)}
    )
    assert_derivatives_match(dt, q, qd, qdd)
    assert gen.amplitude_scale == 0.5
    s = gen.sample()
    assert s.hip == pytest.approx(0.5 * DEFAULT_HIP.value(s.phase), abs=1e-12)
    assert s.knee_acc == pytest.approx(0.5 * DEFAULT_KNEE.d2(s.phase) / 1.2**2, abs=1e-9)


def test_retarget_in_mid_transition_stays_consistent():
    dt = 2e-4
    gen = GaitGenerator(period_s=2.0, ramp_time_s=0.5, smoothing_time_s=1.0)
    events = {
        int(0.3 / dt): lambda g: g.set_period(0.8),  # during the ramp
        int(0.9 / dt): lambda g: g.set_period(3.0),  # mid-transition reversal
        int(1.2 / dt): lambda g: g.set_amplitude(1.3),
        int(1.5 / dt): lambda g: g.set_amplitude(0.2),
    }
    _, q, qd, qdd, _ = run(gen, dt, int(4.0 / dt), events=events)
    assert_derivatives_match(dt, q, qd, qdd)
    assert gen.period_s == pytest.approx(3.0)


def test_reversing_a_slow_down_midway_never_stalls_the_phase():
    # Carrying the rate of a 0.5 s -> 20 s transition into a new one toward 19.9 s
    # would take an unguarded quintic through a negative phase rate (stride reversal).
    dt = 0.001
    gen = GaitGenerator(period_s=0.5, ramp_time_s=0.5, smoothing_time_s=1.0)
    events = {1000: lambda g: g.set_period(20.0), 1620: lambda g: g.set_period(19.9)}
    _, q, qd, qdd, phase = run(gen, dt, 4000, events=events)
    inc = np.diff(np.unwrap(phase, period=1.0))
    assert np.all(inc > 0.0)
    assert np.all(np.isfinite(qdd))
    assert gen.period_s == pytest.approx(19.9)


def test_repeating_a_command_does_not_restart_the_transition():
    once = GaitGenerator(period_s=2.0, ramp_time_s=0.5, smoothing_time_s=1.0)
    again = GaitGenerator(period_s=2.0, ramp_time_s=0.5, smoothing_time_s=1.0)
    once.set_period(1.0)
    again.set_period(1.0)
    for _ in range(1200):
        a = once.step(0.001)
        again.set_period(1.0)
        again.set_amplitude(1.0)
        again.start()
        b = again.step(0.001)
    assert a == b and once.period_s == 1.0


@settings(max_examples=25, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.0, 3.0), st.sampled_from(['period', 'amp']), st.floats(0.0, 1.0)),
        min_size=1,
        max_size=6,
    )
)
def test_random_command_sequences_keep_reference_finite_and_moving_forward(cmds):
    dt = 0.002
    gen = GaitGenerator(period_s=1.0, ramp_time_s=0.5, smoothing_time_s=0.6)
    events = {}
    for t_cmd, kind, x in cmds:
        if kind == 'period':
            value = 0.5 + x * (PERIOD_MAX_S - 0.5)
            events[int(t_cmd / dt)] = lambda g, v=value: g.set_period(v)
        else:
            events[int(t_cmd / dt)] = lambda g, v=1.5 * x: g.set_amplitude(v)
    _, q, qd, qdd, phase = run(gen, dt, int(5.0 / dt), events=events)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))
    assert np.all(np.diff(np.unwrap(phase, period=1.0)) > 0.0)
    assert_derivatives_match(dt, q, qd, qdd, rel=2e-2)


# -- generator: stop ----------------------------------------------------------------------


def test_stop_returns_smoothly_to_start_pose():
    dt = 2e-4
    gen = GaitGenerator(period_s=1.0, ramp_time_s=0.8, start_pose=(0.05, 0.1))
    _, q, qd, qdd, _ = run(gen, dt, int(2.5 / dt), events={int(1.3 / dt): lambda g: g.stop()})
    assert_derivatives_match(dt, q, qd, qdd)
    assert gen.at_rest and not gen.running
    s = gen.sample()
    assert (s.hip, s.knee) == (0.05, 0.1)
    assert (s.hip_vel, s.knee_vel, s.hip_acc, s.knee_acc) == (0.0,) * 4


def test_stop_during_ramp_then_restart_stays_consistent():
    dt = 2e-4
    gen = GaitGenerator(period_s=1.0, ramp_time_s=1.0)
    events = {int(0.4 / dt): lambda g: g.stop(), int(0.9 / dt): lambda g: g.start()}
    _, q, qd, qdd, _ = run(gen, dt, int(3.0 / dt), events=events)
    assert_derivatives_match(dt, q, qd, qdd)
    assert gen.blend == 1.0 and gen.running


def test_not_running_stands_still():
    gen = GaitGenerator(running=False)
    for _ in range(100):
        s = gen.step(0.01)
    assert (s.hip, s.knee, s.hip_vel, s.knee_acc) == (0.0, 0.0, 0.0, 0.0)


def test_reset_returns_to_rest():
    gen = GaitGenerator()
    for _ in range(500):
        gen.step(0.01)
    gen.reset(start_phase=0.25)
    s = gen.sample()
    assert gen.time_s == 0.0 and s.phase == 0.25 and (s.hip, s.knee) == (0.0, 0.0)


# -- validation ---------------------------------------------------------------------------


@pytest.mark.parametrize('dt', [0.0, -0.001, float('nan'), float('inf'), 5.0, 'x', None, True])
def test_step_rejects_bad_dt(dt):
    with pytest.raises(InputError, match='dt'):
        GaitGenerator().step(dt)


@pytest.mark.parametrize('period', [0.1, 25.0, float('nan'), float('inf'), 'fast', None])
def test_set_period_rejects_bad_values(period):
    with pytest.raises(InputError, match='period_s'):
        GaitGenerator().set_period(period)


@pytest.mark.parametrize('scale', [-0.1, 2.0, float('nan')])
def test_set_amplitude_rejects_bad_values(scale):
    with pytest.raises(InputError, match='amplitude_scale'):
        GaitGenerator().set_amplitude(scale)


@pytest.mark.parametrize(
    'kwargs, key',
    [
        ({'period_s': 0.2}, 'period_s'),
        ({'period_s': float('nan')}, 'period_s'),
        ({'amplitude_scale': 3.0}, 'amplitude_scale'),
        ({'ramp_time_s': 0.0}, 'ramp_time_s'),
        ({'smoothing_time_s': -1.0}, 'smoothing_time_s'),
        ({'start_phase': 1.0}, 'start_phase'),
        ({'start_pose': (0.0,)}, 'start_pose'),
        ({'start_pose': (0.0, 3.0)}, 'start_pose'),
        ({'hip': 'curve'}, 'hip'),
    ],
)
def test_constructor_rejects_bad_config(kwargs, key):
    with pytest.raises(ConfigError, match=key):
        GaitGenerator(**kwargs)


def test_from_dict():
    gen = GaitGenerator.from_dict(
        {
            'period_s': 1.5,
            'amplitude_scale': 0.8,
            'start_knee_rad': 0.1,
            'knee': {'a0_deg': 20.0, 'a_deg': [10.0], 'b_deg': [0.0]},
        }
    )
    assert gen.period_s == 1.5 and gen.amplitude_scale == 0.8
    assert gen.start_pose == (0.0, 0.1)
    for _ in range(3000):  # past the default ramp of one period
        s = gen.step(0.001)
    assert s.knee == pytest.approx(0.8 * math.radians(20 + 10 * math.cos(2 * math.pi * s.phase)))
    assert GaitGenerator.from_dict({}).period_s == 2.0


@pytest.mark.parametrize(
    'cfg, fragment',
    [
        ({'period_s': 0.1}, 'gait.period_s'),
        ({'ramp_time_s': 'slow'}, 'gait.ramp_time_s'),
        ({'start_hip_rad': 9.0}, 'gait.start_hip_rad'),
        ({'start_phase': 1.5}, 'gait.start_phase'),
        ({'hip': {'a0_deg': 1.0}}, 'gait.hip.a_deg'),
    ],
)
def test_from_dict_errors_name_the_key_path(cfg, fragment):
    with pytest.raises(ConfigError, match=fragment):
        GaitGenerator.from_dict(cfg)


def test_sample_batch_validates_and_wraps():
    out = sample_batch([0.25, 1.25, -0.75], 2.0)
    np.testing.assert_allclose(out.phase, 0.25)
    np.testing.assert_allclose(out.q, out.q[[0, 0, 0]], atol=1e-12)
    with pytest.raises(InputError, match='phase'):
        sample_batch([0.1, float('nan')], 2.0)
    with pytest.raises(InputError, match='period_s'):
        sample_batch([0.1], 0.0)
