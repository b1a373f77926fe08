"""Planned feed-forward of couple_controller mode: plan (airgait_control.model.planned_law).

Synthetic plans with hand-set commands, orbit and gains, so every expected command is
computed here by hand; the regulator model against the analytic step response of a
first-order lag behind a dead time.
"""

import math

import numpy as np
import pytest
from conftest import CONFIG_DIR, flat

from airgait_common.errors import ConfigError, InputError
from airgait_control.model.couple_law import CoupleControlLaw, LawSettings
from airgait_control.model.params import load_model
from airgait_control.model.planned_law import (
    FeedforwardPlan,
    PlannedCoupleLaw,
    PlanTracker,
    load_plans,
    model_fingerprint,
)

N, D, DT, TAU = 20, 2, 0.005, 0.1  # 0.1 s "gait", 10 ms dead time
NX = 10 + 6 * D
FP = 'a' * 64


def _plan(gains=None, phase0=0.0, **kw):
    t = np.arange(N) / N
    commands = np.column_stack([1e5 + 1e4 * np.sin(2 * math.pi * (t + i / 6)) for i in range(6)])
    states = np.zeros((N, NX))
    states[:, 0] = 0.1 * np.sin(2 * math.pi * t)
    states[:, 1] = 0.5
    states[:, 4:10] = 1e5
    ref = states[:, :2].copy()
    g = np.zeros((N, 6, NX)) if gains is None else gains
    args = dict(
        period_s=N * DT,
        control_dt_s=DT,
        commands_pa=commands,
        states=states,
        gains=g,
        reference_rad=ref,
        regulator_tau_s=TAU,
        regulator_dead_time_s=D * DT,
        fingerprint=FP,
        phase0=phase0,
    )
    args.update(kw)
    return FeedforwardPlan(**args)


def test_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    plan = _plan(gains=rng.normal(size=(N, 6, NX)), phase0=0.25, info={'made_by': 'test'})
    path = tmp_path / 'sub' / 'p.npz'
    plan.save(str(path))
    back = FeedforwardPlan.load(str(path))
    for name in ('commands_pa', 'states', 'gains', 'reference_rad'):
        assert np.array_equal(getattr(back, name), getattr(plan, name))
    assert (back.period_s, back.control_dt_s, back.phase0, back.fingerprint) == (
        plan.period_s,
        plan.control_dt_s,
        0.25,
        FP,
    )
    assert back.info == {'made_by': 'test'} and back.delay_steps == D
    assert [p.period_s for p in load_plans(str(tmp_path / 'sub'))] == [plan.period_s]
    assert load_plans(str(tmp_path / 'missing')) == []
    (tmp_path / 'sub' / 'q.npz').write_bytes(b'junk')
    with pytest.raises(ConfigError, match='not a plan file'):
        load_plans(str(tmp_path / 'sub'))
    rejected = []
    assert len(load_plans(str(tmp_path / 'sub'), rejected)) == 1
    assert rejected[0][0].endswith('q.npz') and 'not a plan file' in rejected[0][1]


@pytest.mark.parametrize(
    'change, match',
    [
        ({'commands_pa': np.zeros((N, 5))}, 'commands_pa'),
        ({'states': np.full((N, NX), np.nan)}, 'non-finite'),
        ({'gains': np.zeros((N, 6, NX + 1))}, 'gains'),
        ({'period_s': 0.1025}, 'whole number'),
        ({'regulator_dead_time_s': 0.0123}, 'whole control steps'),
        ({'regulator_tau_s': -1.0}, 'regulator_tau_s'),
        ({'fingerprint': 'abc'}, 'fingerprint'),
        ({'phase0': 1.0}, 'phase0'),
    ],
)
def test_bad_plans_are_refused_with_the_field_named(change, match):
    with pytest.raises(ConfigError, match=match):
        _plan(**change)


def test_unreadable_files_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match='no such plan file'):
        FeedforwardPlan.load(str(tmp_path / 'none.npz'))
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(b'not a zip')
    with pytest.raises(ConfigError, match='not a plan file'):
        FeedforwardPlan.load(str(bad))


def test_fingerprint_ignores_key_order_and_sees_values():
    a = {'leg': {'thigh': 1.0, 'shank': 2.0}, 'x': [1, 2]}
    b = {'x': [1, 2], 'leg': {'shank': 2.0, 'thigh': 1.0}}
    assert model_fingerprint(a) == model_fingerprint(b)
    assert model_fingerprint(a) != model_fingerprint({**a, 'x': [1, 3]})


def test_regulator_model_matches_the_analytic_step_response():
    tr = PlanTracker(_plan())
    tr.reset(0.0)
    u = 3.0e5
    got = []
    for _ in range(30):
        got.append(tr._p[0])
        tr.observe([u] * 6)
    # p_k = u (1 - exp(-(k - D) dt / tau)) once the dead time has passed.
    want = [0.0 if k <= D else u * -math.expm1(-(k - D) * DT / TAU) for k in range(30)]
    assert got == pytest.approx(want, rel=1e-12, abs=1e-9)


def test_on_the_orbit_the_command_is_the_plan():
    plan = _plan(gains=np.random.default_rng(2).normal(size=(N, 6, NX)))
    tr = PlanTracker(plan)
    k = 7
    x = plan.states[k]
    tr._p = list(x[4:10])
    tr._pending = [list(x[10 + 6 * j : 16 + 6 * j]) for j in range(D)]
    cmd, clamped = tr.command(k / N, x[:2], x[2:4])
    assert cmd == pytest.approx(plan.commands_pa[k], abs=1e-6) and not any(clamped)


def test_lead_takes_the_feed_forward_ahead_and_the_feedback_at_the_phase():
    gains = np.zeros((N, 6, NX))
    gains[:, 0, 0] = 1.0e6
    plan = _plan(gains=gains)
    tr = PlanTracker(plan)
    tr.reset(1e5)
    k = 7
    q = (plan.states[k, 0] - 0.01, plan.states[k, 1])  # 10 kPa of hip correction
    # 1.5 steps of lead: halfway between the feed-forward of steps k+1 and k+2; the
    # feedback still compares the state with the plan's at step k.
    cmd, _ = tr.command(k / N, q, plan.states[k, 2:4], lead_s=1.5 * DT)
    u = 0.5 * (plan.commands_pa[k + 1] + plan.commands_pa[k + 2])
    assert cmd[0] == pytest.approx(u[0] + 1.0e6 * 0.01, rel=1e-12)
    assert cmd[1:] == pytest.approx(u[1:], rel=1e-12)
    # Past the end of the cycle it wraps to its start.
    cmd, _ = tr.command((N - 1) / N, plan.states[N - 1, :2], plan.states[N - 1, 2:4], DT)
    assert cmd[1:] == pytest.approx(plan.commands_pa[0][1:], rel=1e-12)
    with pytest.raises(InputError):
        tr.command(k / N, q, (0.0, 0.0), lead_s=-DT)
    with pytest.raises(InputError):
        tr.command(k / N, q, (0.0, 0.0), lead_s=math.nan)


def test_feedback_and_its_bounds_by_hand():
    gains = np.zeros((N, 6, NX))
    gains[:, 0, 0] = 1.0e6  # Pa per rad of hip error on muscle 0
    gains[:, 1, 1] = -5.0e6  # muscle 1 reacts to the knee, the other way
    plan = _plan(gains=gains)
    tr = PlanTracker(plan, max_correction_pa=1.0e5)
    tr.reset(1e5)
    k = 3
    q_hip = plan.states[k, 0] - 0.02  # 0.02 rad short of the orbit
    q_knee = plan.states[k, 1] + 0.05  # 0.05 rad past it
    cmd, clamped = tr.command(k / N, (q_hip, q_knee), (0.0, 0.0))
    u = plan.commands_pa[k]
    assert cmd[0] == pytest.approx(u[0] + 1.0e6 * 0.02)  # 20 kPa more
    assert cmd[1] == pytest.approx(u[1] + 1.0e5)  # 250 kPa asked, bounded
    assert clamped[:2] == (False, True)
    tr2 = PlanTracker(plan, max_pressure_pa=1.05e5)
    cmd2, clamped2 = tr2.command(k / N, (q_hip, q_knee), (0.0, 0.0))
    assert max(cmd2) <= 1.05e5 and any(clamped2)


def test_phase_maps_to_steps_through_phase0():
    tr = PlanTracker(_plan(phase0=0.25))
    assert tr.index(0.25) == 0
    assert tr.index(0.30) == 1
    assert tr.index(0.20) == N - 1
    assert tr.index(1.25) == 0


def test_matches_period_and_reference():
    plan = _plan()
    tr = PlanTracker(plan, period_tolerance=0.01, reference_tolerance_rad=0.02)
    assert tr.matches(0.1) and tr.matches(0.1009) and not tr.matches(0.102)
    assert not tr.matches(float('nan'))
    k = 5
    ref = plan.reference_rad[k]
    assert tr.matches(0.1, k / N, (ref[0] + 0.019, ref[1]))
    assert not tr.matches(0.1, k / N, (ref[0], ref[1] - 0.021))  # e.g. a start ramp
    assert not tr.matches(0.1, float('nan'), ref)


def test_non_finite_inputs_raise():
    tr = PlanTracker(_plan())
    with pytest.raises(InputError):
        tr.command(0.1, (math.nan, 0.0), (0.0, 0.0))
    with pytest.raises(InputError):
        tr.observe([0.0] * 5)


@pytest.fixture(scope='module')
def model():
    return load_model(f'{CONFIG_DIR}/airgait_model.yaml')


def _couple(model, tau=0.1):
    settings = LawSettings(base_force_n=300.0, regulator_tau_s=tau, regulator_dead_time_s=0.02)
    return CoupleControlLaw(model.dynamics, model.geometry, model.fit, settings)


def test_plans_for_another_model_or_rate_are_refused(model):
    fp = model_fingerprint(model.raw)
    plan = _plan(
        fingerprint=fp,
        regulator_dead_time_s=0.02,
        control_dt_s=0.005,
        gains=np.zeros((N, 6, 10 + 6 * 4)),
        states=np.zeros((N, 10 + 6 * 4)),
    )
    with pytest.raises(ConfigError, match='another model'):
        PlannedCoupleLaw(_couple(model), [plan], 'b' * 64, 0.005)
    with pytest.raises(ConfigError, match='control step'):
        PlannedCoupleLaw(_couple(model), [plan], fp, 0.002)
    with pytest.raises(ConfigError, match='regulator model'):
        PlannedCoupleLaw(_couple(model, tau=0.05), [plan], fp, 0.005)
    # Asked to, it leaves them out and says why instead.
    rejected = []
    law = PlannedCoupleLaw(_couple(model), [plan, plan], 'b' * 64, 0.005, rejected=rejected)
    assert law.trackers == [] and len(rejected) == 2 and 'another model' in rejected[0][1]


def _open_loop_plan(model):
    """The model's fingerprint and a plan for it with zero gains (its commands as they are)."""
    fp = model_fingerprint(model.raw)
    states = np.zeros((N, 10 + 6 * 4))
    states[:, 1] = 0.5
    plan = _plan(
        fingerprint=fp,
        regulator_dead_time_s=0.02,
        states=states,
        gains=np.zeros((N, 6, 10 + 6 * 4)),
    )
    return fp, plan


def test_planned_law_falls_back_to_the_couple_law_and_keeps_its_model(model):
    fp, plan = _open_loop_plan(model)
    law = PlannedCoupleLaw(_couple(model), [plan], fp, 0.005)
    ref = _couple(model)
    args = (0.1, 0.5, 0.0, 0.0, 0.0, 0.0, 0.1, 0.5, 0.0, 0.0)
    sent = []
    # Another period: the couple law's command, exactly.
    law.set_phase(0.3, 2.0)
    out = law.command(0.005, *flat(*args))
    assert out.pressures == ref.command(0.005, *flat(*args)).pressures
    assert law.active_period_s is None
    sent.append(out.pressures)
    # The plan's period and reference: the plan's command (zero gains: U_k itself).
    k = 4
    q_ref = plan.reference_rad[k]
    law.set_phase(k / N, 0.1)
    args2 = (q_ref[0], q_ref[1], 0.0, 0.0, 0.0, 0.0, q_ref[0], q_ref[1], 0.0, 0.0)
    out = law.command(0.005, *flat(*args2))
    assert out.pressures == pytest.approx(plan.commands_pa[k])
    assert law.active_period_s == pytest.approx(0.1)
    sent.append(out.pressures)
    # Its regulator model saw both commands: with 4 steps of dead time, still the start.
    tracker = law.trackers[0]
    assert tracker._pending[-2:] == [list(sent[0]), list(sent[1])]
    assert tracker._p == [0.0] * 6
    # A law reset keeps the regulator model (the regulators do not reset with the law).
    law.reset()
    assert tracker._pending[-1] == list(sent[1])
    law.observe([1.0] * 6)
    assert tracker._pending[-1] == [1.0] * 6
    law.reset_regulators(2.0e5)
    assert tracker._p == [2.0e5] * 6
    # The bi-articular pair switched off: the plan (which drives it) does not apply.
    law.couple.set_settings(law.couple.settings.replace(use_biarticular=False))
    law.set_phase(k / N, 0.1)
    law.command(0.005, *flat(*args2))
    assert law.active_period_s is None
    law.couple.set_settings(law.couple.settings.replace(use_biarticular=True))
    # Regulator compensation changed at run time: the plan no longer applies.
    law.couple.set_settings(law.couple.settings.replace(regulator_tau_s=0.05))
    law.set_phase(k / N, 0.1)
    out = law.command(0.005, *flat(*args2))
    assert law.active_period_s is None


def _slewed_couple(model):
    settings = LawSettings(
        base_force_n=300.0, regulator_tau_s=0.1, regulator_dead_time_s=0.02, max_slew_pa_per_s=5e6
    )
    return CoupleControlLaw(model.dynamics, model.geometry, model.fit, settings)


def test_predictive_fallback_commands_where_no_plan_fits_and_follows_the_plan(model):
    from airgait_control.model.mpc import MpcSettings, PredictiveCoupleLaw

    fp, plan = _open_loop_plan(model)
    couple = _slewed_couple(model)
    mpc = PredictiveCoupleLaw(couple, DT, MpcSettings(mpc_budget_s=0.0))
    law = PlannedCoupleLaw(couple, [plan], fp, DT, fallback=mpc)
    # A twin predictive law on its own couple law, fed the same steps: the reference.
    twin = PredictiveCoupleLaw(_slewed_couple(model), DT, MpcSettings(mpc_budget_s=0.0))
    with pytest.raises(ConfigError, match='same couple law'):
        PlannedCoupleLaw(_slewed_couple(model), [plan], fp, DT, fallback=twin)
    args = (0.1, 0.5, 0.0, 0.0, 0.0, 0.0, 0.1, 0.5, 0.0, 0.0)
    for i in range(3):
        # Another period: the predictive law's command, exactly.
        for target in (law, twin):
            target.set_phase(0.3 + i * DT / 2.0, 2.0)
        out = law.command(DT, *flat(*args))
        assert out.pressures == twin.command(DT, *flat(*args)).pressures
        assert law.active_period_s is None and mpc.last.solved
    # The plan engages at its reference; the couple law's slew limiter starts from what the
    # predictive law sent last (not from the couple law's own command), 5e6 Pa/s * 5 ms.
    last = np.array(out.pressures)
    k = 4
    q_ref = plan.reference_rad[k]
    law.set_phase(k / N, 0.1)
    args2 = (q_ref[0], q_ref[1], 0.0, 0.0, 0.0, 0.0, q_ref[0], q_ref[1], 0.0, 0.0)
    out = law.command(DT, *flat(*args2))
    assert law.active_period_s == pytest.approx(0.1)
    want = np.clip(plan.commands_pa[k], last - 5e6 * DT, last + 5e6 * DT)
    assert np.allclose(out.pressures, want, rtol=0, atol=1e-6)
    # The predictive law's regulator model followed the plan's command.
    assert np.allclose(mpc._sent, want, rtol=0, atol=1e-6)
    # Engaged, the plan holds on to a reference 1.5 tolerances off its own; a fresh law
    # does not take it there; past 2 tolerances the plan lets go.
    tol = law.trackers[0].reference_tolerance_rad
    k = 5
    off = plan.reference_rad[k] + np.array([1.5 * tol, 0.0])
    args3 = (off[0], off[1], 0.0, 0.0, 0.0, 0.0, off[0], off[1], 0.0, 0.0)
    law.set_phase(k / N, 0.1)
    law.command(DT, *flat(*args3))
    assert law.active_period_s == pytest.approx(0.1)
    fresh = PlannedCoupleLaw(_slewed_couple(model), [plan], fp, DT)
    fresh.set_phase(k / N, 0.1)
    fresh.command(DT, *flat(*args3))
    assert fresh.active_period_s is None
    k = 6
    off = plan.reference_rad[k] + np.array([0.0, 2.5 * tol])
    law.set_phase(k / N, 0.1)
    law.command(DT, *flat(off[0], off[1], 0.0, 0.0, 0.0, 0.0, off[0], off[1], 0.0, 0.0))
    assert law.active_period_s is None
