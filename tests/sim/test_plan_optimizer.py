"""`airgait plan` pieces and the shipped plans (airgait_sim.plan_optimizer, mode: plan).

References: scipy's discrete algebraic Riccati solver for the periodic LQR, the plant's
own nonlinear step for the linearization, exact state restoration for the state vector,
and the tracking targets (with the feedback removed as the control that must fail).
"""

import copy
import os

import numpy as np
import pytest
import scipy.linalg
from conftest import CONFIG_DIR

from airgait_common.errors import InputError
from airgait_common.param_spec import node_parameters
from airgait_control.model.params import load_model
from airgait_control.model.planned_law import FeedforwardPlan, load_plans, model_fingerprint
from airgait_sim.harness import build
from airgait_sim.plan_optimizer import linearize, orbit, periodic_lqr, plan_file_name

PLANS_DIR = os.path.join(CONFIG_DIR, 'plans')


def test_periodic_lqr_of_a_constant_system_is_the_dare_gain():
    rng = np.random.default_rng(4)
    a = np.array([[1.0, 0.05, 0.0], [0.0, 1.0, 0.05], [-0.2, -0.1, 0.9]])
    b = rng.normal(size=(3, 2))
    q = np.diag([10.0, 1.0, 0.1])
    r = np.diag([0.5, 2.0])
    n = 7
    gains, sweeps = periodic_lqr(
        np.repeat(a[None], n, 0), np.repeat(b[None], n, 0), q, r, tol=1e-13, max_sweeps=400
    )
    p = scipy.linalg.solve_discrete_are(a, b, q, r)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    assert np.allclose(gains, k[None], rtol=1e-8, atol=1e-10)
    assert sweeps < 400


def test_periodic_lqr_stabilizes_a_periodic_system():
    # A system unstable at every step (|eig| > 1) with an input that rotates over the
    # period: the product of the closed-loop steps must be a contraction.
    n = 12
    a = np.array([[1.05, 0.1], [0.0, 1.02]])
    bs = [np.array([[np.cos(2 * np.pi * k / n)], [np.sin(2 * np.pi * k / n)]]) for k in range(n)]
    gains, _ = periodic_lqr(np.repeat(a[None], n, 0), np.array(bs), np.eye(2), np.eye(1) * 0.1)
    mono = np.eye(2)
    for k in range(n):
        mono = (a - bs[k] @ gains[k]) @ mono
    assert max(abs(np.linalg.eigvals(mono))) < 0.9
    assert max(abs(np.linalg.eigvals(np.linalg.matrix_power(a, n)))) > 1.0


@pytest.fixture(scope='module')
def plant():
    _, plant, _ = build(CONFIG_DIR, seed=2, mismatch=False, q0=(0.2, 0.6))
    plant.set_pressure_command([2.0e5, 1.5e5, 2.5e5, 1.0e5, 2.0e5, 1.8e5])
    plant.run(40)
    return plant


def test_state_vector_restores_the_plant_exactly(plant):
    a = copy.deepcopy(plant)
    x = a.state_vector(5)
    assert x.shape == (34,)
    b = copy.deepcopy(plant)
    b.set_pressure_command([0.0] * 6)
    b.run(23)  # somewhere else entirely
    b.set_state_vector(x, 5)
    assert np.array_equal(b.state_vector(5), x)
    # The integrator's cached acceleration is not state: both recompute it from x.
    a.set_state_vector(x, 5)
    u = [3.0e5, 1.0e5, 2.0e5, 2.0e5, 1.0e5, 3.0e5]
    for p in (a, b):
        p.set_pressure_command(u)
        p.run(25)
    assert np.array_equal(a.state_vector(5), b.state_vector(5))
    # Against the never-restored plant, only that cache differs: O(dt²) in 25 steps.
    c = copy.deepcopy(plant)
    c.set_pressure_command(u)
    c.run(25)
    assert np.allclose(c.state_vector(5)[:4], a.state_vector(5)[:4], rtol=0, atol=1e-6)


def test_state_vector_refuses_wrong_sizes(plant):
    p = copy.deepcopy(plant)
    with pytest.raises(InputError):
        p.set_state_vector(np.zeros(33), 5)
    with pytest.raises(InputError, match='whole number'):
        p.state_vector(3)  # 20 ms dead time is not 3 ms steps


def test_regulator_pending_round_trip(plant):
    regs = copy.deepcopy(plant.regulators)
    pending = regs.pending(5)
    assert len(pending) == 4
    regs.restore(regs.pressures(), pending, 5)
    assert regs.pending(5) == pending
    assert regs.pending(1) == [c for c in pending for _ in range(5)]


def test_linearization_predicts_the_nonlinear_step(plant):
    p = copy.deepcopy(plant)
    x0 = p.state_vector(5)
    u0 = np.array([2.2e5, 1.6e5, 2.4e5, 1.1e5, 2.1e5, 1.7e5])
    a, b = linearize(p, x0[None], u0[None], 5)
    rng = np.random.default_rng(0)
    dx = np.r_[
        rng.normal(scale=2e-3, size=2),
        rng.normal(scale=2e-2, size=2),
        rng.normal(scale=2e3, size=30),
    ]
    du = rng.normal(scale=2e3, size=6)

    def step(x, u):
        w = copy.deepcopy(plant)
        w.set_state_vector(x, 5)
        w.set_pressure_command(u)
        w.run(5)
        return w.state_vector(5)

    actual = step(x0 + dx, u0 + du) - step(x0, u0)
    predicted = a[0] @ dx + b[0] @ du
    # First order: the error is second order in the (small) deviation.
    assert np.linalg.norm(predicted - actual) < 0.02 * np.linalg.norm(actual)
    # The delay line is exact: the newest pending command is the one just sent.
    assert np.allclose(b[0][-6:], np.eye(6))


def test_orbit_is_periodic_under_the_shipped_plan():
    plan = _shipped(1.0)
    _, plant, _ = build(CONFIG_DIR, seed=1, mismatch=False)
    plant.set_state_vector(plan.states[0], 5)
    states = orbit(plant, plan.commands_pa, 5, cycles=2)
    # Started on the orbit, the model stays on it (within its convergence).
    err = np.abs(np.degrees(states[:, :2] - plan.states[:, :2])).max()
    assert err < 0.5


def _shipped(period):
    path = os.path.join(PLANS_DIR, plan_file_name(period))
    return FeedforwardPlan.load(path)


def test_shipped_plans_fit_the_shipped_model_and_controller():
    plans = load_plans(PLANS_DIR)
    assert 1.0 in [p.period_s for p in plans]
    model = load_model(os.path.join(CONFIG_DIR, 'airgait_model.yaml'))
    params = node_parameters(CONFIG_DIR, 'couple_controller')
    for plan in plans:
        # A model change without `airgait plan --period P --out config/plans/...` fails here.
        assert plan.fingerprint == model_fingerprint(model.raw), plan.period_s
        assert plan.control_dt_s == pytest.approx(1.0 / params['rate_hz'])
        assert plan.regulator_tau_s == pytest.approx(params['regulator_tau_s'])
        assert plan.regulator_dead_time_s == pytest.approx(params['regulator_dead_time_s'])
        assert np.all(plan.commands_pa >= 0.0) and np.all(plan.commands_pa <= 6.0e5)


def _run_plan(period, zero_gains=False):
    from airgait_bringup.experiment import make_law
    from airgait_sim.harness import run_closed_loop

    law, plant, params = make_law(CONFIG_DIR, 'couple_plan', seed=1)
    if zero_gains:
        for t in law.trackers:
            t.plan.gains[:] = 0.0
    trace = run_closed_loop(
        law, plant, 6 * period, period_s=period, control_rate_hz=params['rate_hz']
    )
    return trace.metrics(settle_cycles=1), law


def test_plan_meets_the_1s_targets_on_the_mismatched_leg():
    # On the loop with the bridge's rules and the live timing (the harness default): the
    # couple law walks the ramp, then the plan takes the leg onto its orbit within the
    # first scored cycles; the commands it plays are held to the slew limit.
    m, law = _run_plan(1.0)
    assert law.active_period_s == pytest.approx(1.0)  # the plan, not the fallback
    assert m.get('estop') is None
    for joint in ('hip', 'knee'):
        assert m[joint]['rmse_deg'] <= 3.0, m[joint]
        assert abs(m[joint]['time_shift_ms']) <= 20.0, m[joint]


def test_without_its_feedback_the_plan_misses():
    # The feed-forward alone was planned on the body without mismatch: on the real
    # (mismatched) leg it drifts, so the LQR gains are what make the result.
    m, _ = _run_plan(1.0, zero_gains=True)
    assert max(m['hip']['rmse_deg'], m['knee']['rmse_deg']) > 3.5


def test_airgait_plan_writes_a_plan_for_the_shipped_model(tmp_path):
    from airgait_bringup.cli import main

    out = tmp_path / 'plan_1s.npz'
    assert (
        main(
            ['plan', '--period', '1.0', '--max-evaluations', '1', '--jobs', '1', '--out', str(out)]
        )
        == 0
    )
    plan = FeedforwardPlan.load(str(out))
    model = load_model(os.path.join(CONFIG_DIR, 'airgait_model.yaml'))
    assert plan.fingerprint == model_fingerprint(model.raw)
    assert (plan.n_steps, plan.state_size, plan.delay_steps) == (200, 34, 4)
    assert 0.0 <= plan.phase0 < 1.0 and plan.info['made_by'] == 'airgait plan'
    # The orbit closes: one more step of the model from the last state lands near the first.
    _, model_plant, _ = build(CONFIG_DIR, seed=1, mismatch=False)
    model_plant.set_state_vector(plan.states[-1], 5)
    model_plant.set_pressure_command(plan.commands_pa[-1])
    model_plant.run(5)
    gap = np.degrees(np.abs(model_plant.state_vector(5)[:2] - plan.states[0, :2]))
    assert gap.max() < 1.0, gap
    # The state's delay line holds the commands that were sent.
    assert np.allclose(plan.states[1, -6:], plan.commands_pa[0])


def test_plan_recovers_within_a_cycle_after_the_muscles_vent():
    # An 80 ms gap in commanding (as after stale inputs: the plant vents, the controller
    # assumes vented regulators when it resumes), then the plan must be back on its orbit.
    from airgait_bringup.experiment import make_law
    from airgait_sim.harness import run_closed_loop

    def per_cycle(vent):
        law, plant, params = make_law(CONFIG_DIR, 'couple_plan', seed=1)
        command = law.command
        clock = {}

        def vented(dt, *args):
            out = command(dt, *args)
            if vent and 4.3 <= clock['t'] < 4.38:
                law.reset_regulators(0.0)
                return out._replace(pressures=(0.0,) * 6)
            return out

        law.command = vented
        trace = run_closed_loop(
            law, plant, 7.0, period_s=1.0, on_step=lambda k, t, gait, law_: clock.update(t=t)
        )
        t = trace.t
        out = []
        for c in range(3, 7):
            sel = (t >= c) & (t < c + 1)
            err = np.degrees(trace.data[sel][:, 1:3] - trace.data[sel][:, 3:5])
            out.append(np.sqrt(np.mean(err**2, axis=0)))
        return np.array(out)

    calm, hit = per_cycle(False), per_cycle(True)
    assert hit[1].max() > calm[1].max() + 0.2  # the vent did disturb cycle 4-5
    assert np.allclose(hit[2:], calm[2:], atol=0.1)  # and was gone by the next one
