"""Predictive couple control (model.mpc, model.preview) against independent references."""

import copy
import math
import os

import numpy as np
import pytest
from conftest import CONFIG_DIR, SlowHost, flat

from airgait_common.errors import ConfigError, InputError
from airgait_control.model.couple_law import CoupleControlLaw, LawSettings
from airgait_control.model.gait import GaitGenerator
from airgait_control.model.mpc import (
    MpcSettings,
    PredictiveCoupleLaw,
    interpolation_matrix,
    knot_steps,
)
from airgait_control.model.params import load_model
from airgait_control.model.preview import ReferencePreview

DT = 0.005


@pytest.fixture(scope='module')
def model():
    return load_model(os.path.join(CONFIG_DIR, 'airgait_model.yaml'))


def _couple(model, **changes):
    settings = LawSettings(
        base_force_n=300.0,
        regulator_tau_s=0.1,
        regulator_dead_time_s=0.02,
        max_slew_pa_per_s=5e6,
        **changes,
    )
    return CoupleControlLaw(model.dynamics, model.geometry, model.fit, settings)


def _mpc(model, **changes):
    return PredictiveCoupleLaw(_couple(model), DT, MpcSettings(mpc_budget_s=0.0, **changes))


@pytest.mark.parametrize('period, amplitude', [(2.0, 1.0), (1.0, 0.6), (0.9, 1.2)])
def test_preview_of_steady_gait_is_the_generator_ahead(period, amplitude):
    gen = GaitGenerator(period_s=period, amplitude_scale=amplitude, ramp_time_s=0.5)
    for _ in range(int(round(1.3 / DT))):
        now = gen.step(DT)
    preview = ReferencePreview()
    times = np.arange(40) * DT
    q, qd, qdd = preview.preview(now.phase, now.period_s, now.q, now.qd, now.qdd, times)
    ahead = [now] + [gen.step(DT) for _ in range(39)]
    assert preview.last_on_curve
    assert preview.last_gain == pytest.approx(amplitude, rel=1e-6)
    np.testing.assert_allclose(q, [s.q for s in ahead], atol=1e-9)
    np.testing.assert_allclose(qd, [s.qd for s in ahead], atol=1e-7)
    np.testing.assert_allclose(qdd, [s.qdd for s in ahead], atol=1e-5)


def test_preview_of_another_curve_is_its_taylor_expansion():
    preview = ReferencePreview()
    times = np.array([0.0, 0.1])
    # A sine at a phase where the gait curve is nowhere near it.
    q, qd, qdd = preview.preview(0.3, 1.0, (0.5, -0.4), (3.0, 2.0), (-5.0, 40.0), times)
    assert not preview.last_on_curve
    np.testing.assert_allclose(q[1], (0.5 + 0.3 - 0.025, -0.4 + 0.2 + 0.2))
    np.testing.assert_allclose(qd[1], (2.5, 6.0))
    with pytest.raises(InputError):
        preview.preview(math.nan, 1.0, (0, 0), (0, 0), (0, 0), times)


def test_knots_and_interpolation():
    steps = knot_steps(40, 8)
    assert steps[0] == 0 and steps[-1] == 39 and np.all(np.diff(steps) >= 1)
    t = interpolation_matrix(steps, 40)
    np.testing.assert_allclose(t.sum(axis=1), 1.0)
    z = np.arange(len(steps), dtype=float) ** 2
    u = t @ z
    np.testing.assert_allclose(u[steps], z)  # knots are hit
    assert np.all(np.diff(u) >= 0.0)  # linear in between, monotone here
    with pytest.raises(ConfigError):
        knot_steps(1, 8)


def test_linearization_matches_the_forward_dynamics(model):
    """Jacobians against central differences of a scalar, independent evaluation."""
    law = _mpc(model)
    law._build()
    rng = np.random.default_rng(3)
    n = 5
    q = np.column_stack((rng.uniform(-0.1, 0.4, n), rng.uniform(0.1, 1.0, n)))
    qd = rng.uniform(-2.0, 2.0, (n, 2))
    p = rng.uniform(1e5, 4e5, (n, 6))
    rq = np.vstack((q, q[-1:]))
    acc, jq, jqd, jp = law._linearize(q, qd, p, law._geometry_at(rq, n))

    def accel(qq, vv, pp):
        _, kk, ah, ak = model.geometry.evaluate(qq[0], qq[1])
        f = [model.fit.force(pp[i], kk[i]) for i in range(6)]
        tau = (
            sum(fi * a for fi, a in zip(f, ah, strict=True)),
            sum(fi * a for fi, a in zip(f, ak, strict=True)),
        )
        return np.array(model.dynamics.forward_dynamics(tuple(qq), tuple(vv), tau))

    for k in range(n):
        np.testing.assert_allclose(acc[k], accel(q[k], qd[k], p[k]), rtol=1e-9, atol=1e-9)
        for i, eps in ((0, 1e-6), (1, 1e-6)):
            e = np.zeros(2)
            e[i] = eps
            d_q = (accel(q[k] + e, qd[k], p[k]) - accel(q[k] - e, qd[k], p[k])) / (2 * eps)
            d_v = (accel(q[k], qd[k] + e, p[k]) - accel(q[k], qd[k] - e, p[k])) / (2 * eps)
            np.testing.assert_allclose(jq[k][:, i], d_q, rtol=2e-3, atol=2e-2)
            np.testing.assert_allclose(jqd[k][:, i], d_v, rtol=2e-3, atol=1e-3)
        for m in range(6):
            e = np.zeros(6)
            e[m] = 10.0
            d_p = (accel(q[k], qd[k], p[k] + e) - accel(q[k], qd[k], p[k] - e)) / 20.0
            np.testing.assert_allclose(jp[k][:, m], d_p, rtol=1e-5, atol=1e-9)


def test_pressure_prediction_is_the_simulated_regulators(model):
    """The condensed regulator model against the plant's 1 kHz lag + dead time."""
    from airgait_sim.plant.regulator import PressureRegulators

    law = _mpc(model)
    law._build()
    n, d, nk = law._n, law._d, law._nk
    rng = np.random.default_rng(5)
    start = rng.uniform(0.0, 3e5, 6)
    pending = rng.uniform(0.0, 6e5, (d, 6))
    z = rng.uniform(0.0, 6.0, (nk, 6))  # knots, in units of 1e5 Pa
    u = law._t @ z * 1e5  # commands u_0 .. u_{n_in-1}
    p_pred = (
        law._f_p0[:, None] * start + law._f_pend @ pending + (law._h @ z) * 1e5
    )  # pressure at the start of step j
    reg = PressureRegulators(6, 0.1, 0.02, 0.001)
    reg.restore(start, list(pending), 5)
    sim = []
    for j in range(n):
        sim.append(reg.pressures())
        reg.set_command(tuple(u[j]) if j < u.shape[0] else tuple(u[-1]))
        for _ in range(5):
            reg.step()
    np.testing.assert_allclose(p_pred, np.array(sim), rtol=1e-9, atol=1e-6)


def _walk(law, period, duration, seed=1):
    """The leg with 5 % muscle hysteresis in the shipped loop (bridge's rules, timing)."""
    from airgait_sim.harness import build, run_closed_loop

    _, plant, _ = build(CONFIG_DIR, seed=seed, sim_overrides={'hysteresis_fraction': 0.05})
    return run_closed_loop(law, plant, duration, period_s=period)


def test_mpc_respects_range_and_slew_and_beats_the_couple_law_at_1s(model):
    couple = _couple(
        model,
        kp_hip_nm_per_rad=40.0,
        kp_knee_nm_per_rad=20.0,
        kd_hip_nms_per_rad=2.0,
        kd_knee_nms_per_rad=1.0,
        biarticular_share=0.8,
    )
    mpc = PredictiveCoupleLaw(couple, DT, MpcSettings(mpc_budget_s=0.0))
    trace = _walk(mpc, 1.0, 3.0)
    p = trace.data[:, 9:15]
    assert np.isfinite(p).all()
    assert p.min() >= 0.0 and p.max() <= 6e5
    # Every command the MPC itself sent moves at most the slew limit per step.
    assert mpc.fallbacks < 0.05 * len(p)
    step = np.abs(np.diff(p, axis=0)).max(axis=1)
    assert np.mean(step <= 5e6 * DT + 1e-6) > 0.95
    m_mpc = trace.metrics()
    couple2 = _couple(
        model,
        kp_hip_nm_per_rad=40.0,
        kp_knee_nm_per_rad=20.0,
        kd_hip_nms_per_rad=2.0,
        kd_knee_nms_per_rad=1.0,
        biarticular_share=0.8,
    )
    m_couple = _walk(couple2, 1.0, 3.0).metrics()
    # The couple law behind the slew limit at 1 s: about 9 / 12 deg; the MPC a third.
    for joint in ('hip', 'knee'):
        assert m_mpc[joint]['rmse_deg'] < 0.5 * m_couple[joint]['rmse_deg'], (m_mpc, m_couple)


class _Result:
    def __init__(self, status, status_val, x):
        self.info = type(
            'Info', (), {'status': status, 'status_val': status_val, 'iter': 3, 'solve_time': 1e-4}
        )()
        self.x = x


@pytest.mark.parametrize(
    'status, val, reason',
    [
        ('primal infeasible', 3, 'infeasible'),
        ('time limit reached', 8, 'timeout'),
        ('problem non convex', 9, 'unsolved'),
        ('solved', 1, 'non-finite'),
    ],
)
def test_a_failed_solve_falls_back_to_the_couple_law(model, status, val, reason):
    law = _mpc(model)
    args = (0.1, 0.3, 0.5, -0.2, 0.0, 1.0, 0.1, 0.3, 0.5, -0.2)
    law.set_phase(0.2, 1.0)
    law.command(DT, *flat(*args))  # builds the QP
    x = np.full(law._nz, math.nan) if reason == 'non-finite' else np.zeros(law._nz)
    law._solver.solve = lambda **_: _Result(status, val, x)
    want = copy.deepcopy(law.couple).command(DT, *flat(*args)).pressures
    out = law.command(DT, *flat(*args))
    assert law.last.fallback == reason and not law.last.solved
    assert law.fallbacks == 1 and law.fallback_counts[reason] == 1
    assert all(map(math.isfinite, out.pressures))
    np.testing.assert_allclose(out.pressures, want, rtol=1e-9)


def test_a_step_past_its_budget_falls_back(model):
    ticks = iter(np.arange(0.0, 100.0, 0.01))  # 10 ms between clock reads
    law = PredictiveCoupleLaw(
        _couple(model), DT, MpcSettings(mpc_budget_s=0.002), clock=lambda: next(ticks)
    )
    law.set_phase(0.2, 1.0)
    out = law.command(DT, *flat(0.1, 0.3, 0.5, -0.2, 0.0, 1.0, 0.1, 0.3, 0.5, -0.2))
    assert law.last.fallback == 'timeout' and law.fallback_counts['timeout'] == 1
    assert all(map(math.isfinite, out.pressures))


def test_bad_input_and_bad_settings_are_refused(model):
    law = _mpc(model)
    law.set_phase(0.2, 1.0)
    with pytest.raises(InputError):
        law.command(DT, *flat(0.1, 0.3, 0.5, -0.2, 0.0, 1.0, math.nan, 0.3, 0.5, -0.2))
    with pytest.raises(InputError):
        law.observe([1.0] * 5)
    for bad in (
        {'mpc_horizon_s': 0.0},
        {'mpc_knots': 1},
        {'mpc_weight_angle_per_rad2': 0.0},
        {'mpc_min_force_n': math.nan},
        {'mpc_disturbance_gain': 2.0},
        {'mpc_max_iterations': 2.5},
    ):
        with pytest.raises(ConfigError):
            MpcSettings(**bad)


def test_regulator_model_follows_what_the_safety_layer_passes(model):
    law = _mpc(model)
    law.reset_regulators(0.0)
    law.observe([6e5] * 6)
    # The slew limit lets 25 kPa through in one 5 ms step; the lag then moves 4.9 % of it
    # after the 20 ms dead time.
    np.testing.assert_allclose(law._sent, 25e3)
    for _ in range(4):
        law.observe([6e5] * 6)
    alpha = -math.expm1(-DT / 0.1)
    np.testing.assert_allclose(law._p, alpha * 25e3, rtol=1e-12)


def test_the_slew_limit_is_the_safety_configs(model):
    from airgait_sim.harness import build

    couple, _, params = build(CONFIG_DIR)
    law = PredictiveCoupleLaw(couple, DT, MpcSettings.from_mapping(params))
    assert couple.settings.max_slew_pa_per_s > 0.0
    assert law._slew_step() == pytest.approx(couple.settings.max_slew_pa_per_s * DT)
    law.reset_regulators(0.0)
    law.observe([6e5] * 6)
    np.testing.assert_allclose(law._sent, couple.settings.max_slew_pa_per_s * DT)


def test_a_late_step_advances_the_regulator_model_by_the_time_elapsed(model):
    on_time, late = _mpc(model), _mpc(model)
    for law in (on_time, late):
        law.reset_regulators(0.0)
        law.observe([2e5] * 6)
    for _ in range(3):
        on_time.observe(on_time._sent)  # the same command held three more steps
    assert late.elapse(4 * DT) == 3
    np.testing.assert_allclose(late._p, on_time._p)
    np.testing.assert_allclose(np.array(late._pending), np.array(on_time._pending))
    assert late.elapse(DT) == 0 and late.elapse(math.nan) == 0


def _walk_on(law, steps, clock=None, slow_until=None):
    gen = GaitGenerator(period_s=2.0, amplitude_scale=1.0, ramp_time_s=0.5)
    outs = []
    for k in range(steps):
        if clock is not None and slow_until is not None and k == slow_until:
            clock.solve_s = 0.0
        ref = gen.step(DT)
        law.set_phase(ref.phase, ref.period_s)
        outs.append((law.command(DT, *flat(*ref.q, *ref.qd, *ref.qdd, *ref.q, *ref.qd)), law.last))
    return outs


def test_a_host_too_slow_for_the_qp_backs_off(model):
    # Every solve takes 10 ms against a 4 ms budget.  The rule: after a timeout no solve
    # for 0.05 s (10 steps), doubled after each timeout that ends a back-off: attempts at
    # steps 0, 11, 32, 73, 154 and 315 of 400, every other step 'overrun'.
    clock = SlowHost(0.010)
    law = PredictiveCoupleLaw(_couple(model), DT, MpcSettings(mpc_budget_s=0.004), clock=clock)
    outs = _walk_on(law, 400)
    attempts = [k for k, (_, info) in enumerate(outs) if info.fallback == 'timeout']
    assert attempts == [0, 11, 32, 73, 154, 315], attempts
    assert law.fallback_counts['overrun'] == 394 and law.solves == 0
    assert all(all(map(math.isfinite, out.pressures)) for out, _ in outs)
    assert all(info.fallback in ('timeout', 'overrun') for _, info in outs)


def test_the_back_off_ends_once_a_solve_is_in_time(model):
    # Slow for the first 40 steps (attempts at 0, 11 and 32; the back-off then runs to
    # step 72), in time afterwards: the solve at 73 is in time and every step solves again.
    clock = SlowHost(0.010)
    law = PredictiveCoupleLaw(_couple(model), DT, MpcSettings(mpc_budget_s=0.004), clock=clock)
    outs = _walk_on(law, 120, clock, slow_until=40)
    fallbacks = [info.fallback for _, info in outs]
    assert [k for k, f in enumerate(fallbacks) if f == 'timeout'] == [0, 11, 32]
    assert all(f == 'overrun' for f in fallbacks[33:73]), fallbacks[33:73]
    assert all(f == '' for f in fallbacks[73:]), fallbacks[73:]
    assert law.solves == 120 - 73
