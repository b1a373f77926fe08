"""The physics bound of `airgait bound`: schedule algebra, replay, and the optimizer.

References are independent of the module: hand-made piecewise-linear schedules, a
second replay loop written here, and the `airgait experiment` row of the same condition.
"""

import copy
import csv
import json
import math

import numpy as np
import pytest
from conftest import CONFIG_DIR

from airgait_common.errors import ConfigError
from airgait_sim.harness import build
from airgait_sim.tracking_bound import PeriodicScheduleProblem, optimal_schedule

DT_C = 0.005


@pytest.fixture(scope='module')
def plant():
    """A reset plant (the problem only copies it)."""
    _, plant, _ = build(CONFIG_DIR, seed=3)
    return plant


def _problem(plant, period=0.2, knot=0.05, cycles=2):
    n = int(round(period / DT_C))
    t = np.arange(n) * DT_C
    ref = np.column_stack([0.1 * np.sin(2 * math.pi * t / period), 0.3 + 0.0 * t])
    return PeriodicScheduleProblem(plant, ref, DT_C, knot, cycles)


def test_expand_is_periodic_linear_interpolation(plant):
    pb = _problem(plant)  # 40 control steps, 4 knots 50 ms apart
    knots = np.zeros((4, 6))
    knots[:, 0] = (0.0, 100.0, 300.0, 500.0)
    s = pb.expand(knots)
    assert s.shape == (40, 6)
    # At the knots, the knot values; halfway, the mean of neighbours; the last span wraps
    # from the last knot back to the first.
    assert s[[0, 10, 20, 30], 0] == pytest.approx([0.0, 100.0, 300.0, 500.0])
    assert s[5, 0] == pytest.approx(50.0)
    assert s[35, 0] == pytest.approx(250.0)
    assert s[39, 0] == pytest.approx(500.0 - 500.0 * 9 / 10)
    assert np.all(s[:, 1:] == 0.0)


def test_knots_from_commands_inverts_expand(plant):
    pb = _problem(plant)
    rng = np.random.default_rng(0)
    knots = rng.uniform(0.0, 6.0e5, size=(4, 6))
    assert np.allclose(pb.knots_from_commands(pb.expand(knots)), knots)


def test_knots_from_commands_clips_to_the_regulator_range(plant):
    pb = _problem(plant)
    k = pb.knots_from_commands(np.full((40, 6), 9.0e5))
    assert np.all(k == pb.p_max_pa)


def test_simulate_matches_a_replay_written_here(plant):
    pb = _problem(plant)
    knots = np.full((4, 6), 2.0e5)
    knots[1, 0] = 5.0e5
    got = pb.simulate(knots, cycles=2)
    p = copy.deepcopy(plant)
    sched = pb.expand(knots)
    want = []
    for _ in range(2):
        for k in range(40):
            p.set_pressure_command(sched[k])
            want.append(p.state.q)
            for _ in range(5):
                p.step()
    assert np.array_equal(got, np.array(want))
    # The problem never advances the plant it was given.
    assert plant.t == 0.0


@pytest.mark.parametrize('knot, cycles', [(0.03, 2), (0.05, 0), (0.25, 2)])
def test_bad_problem_settings_are_refused(plant, knot, cycles):
    with pytest.raises(ConfigError):
        _problem(plant, knot=knot, cycles=cycles)


def test_bad_period_is_refused():
    with pytest.raises(ConfigError, match='period_s'):
        optimal_schedule(CONFIG_DIR, float('nan'))


@pytest.fixture(scope='module')
def short_bound():
    """A short search at the 1 s cycle (50 ms knots, 4 evaluations)."""
    return optimal_schedule(
        CONFIG_DIR, 1.0, seed=1, knot_s=0.05, cycles=2, max_evaluations=4, jobs=2
    )


def test_optimizer_improves_on_its_start_and_respects_bounds(short_bound):
    b = short_bound
    # The start is the couple law's commands made slew-feasible; a few evaluations lower
    # the search's cost (weighted angle errors plus the slew penalty) under the same rules.
    # (The plain RMSE sum need not fall with it: the weights differ.)
    assert b.problem.cost(b.knots_pa) < b.problem.cost(b.start_knots_pa)
    assert b.knots_pa.shape == (20, 6)
    assert np.all(b.knots_pa >= 0.0) and np.all(b.knots_pa <= 6.0e5)
    assert all(math.isfinite(v) for v in b.true_rmse_deg)
    # The replay on the leg without the mismatch is a different plant: other figures.
    other = b.other_plant_metrics
    assert all(math.isfinite(other[j]['rmse_deg']) for j in ('hip', 'knee'))
    assert other['hip']['rmse_deg'] != pytest.approx(b.metrics['hip']['rmse_deg'], rel=1e-6)


def test_controller_figures_are_those_of_airgait_experiment(short_bound):
    from airgait_bringup.experiment import run_condition

    row = run_condition(
        {
            'controller': 'couple',
            'period_s': 1.0,
            'cycles': 4,
            'seed': 1,
            'settle_cycles': 1,
            'config_dir': CONFIG_DIR,
            'out_dir': None,
        }
    )
    for joint in ('hip', 'knee'):
        assert short_bound.controller_metrics[joint]['rmse_deg'] == pytest.approx(
            row[f'{joint}_rmse_deg'], rel=1e-12
        )


def _short_cli_bound(out, *extra):
    """``airgait bound`` at the 1 s cycle, 100 ms knots, one cycle, one evaluation."""
    from airgait_bringup.cli import main

    return main(['bound', '--period', '1.0', '--knot-ms', '100', '--cycles', '1',
                 '--max-evaluations', '1', '--jobs', '1', '--no-plots', '--out-dir', str(out),
                 *extra])  # fmt: skip


def test_cli_writes_a_readable_schedule(tmp_path):
    out = tmp_path / 'b'
    assert _short_cli_bound(out) == 0
    doc = json.loads((out / 'bound.json').read_text())
    assert doc['period_s'] == pytest.approx(1.0)
    with open(out / 'schedule.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 10
    assert [float(r['t_s']) for r in rows] == pytest.approx(np.arange(10) * 0.1)
    assert np.allclose(
        [[float(r[k]) for k in r if k != 't_s'] for r in rows], doc['knots_pa'], rtol=1e-5
    )


def test_cli_sets_the_bound_against_mpc_with_hysteresis(tmp_path, capsys):
    """``--controller mpc --hysteresis 0.05``: the controller row is airgait experiment's
    mpc row on that plant, and the plant the schedule meets has the hysteresis."""
    from airgait_bringup.experiment import run_condition

    out = tmp_path / 'b'
    assert _short_cli_bound(out, '--controller', 'mpc', '--hysteresis', '0.05') == 0
    text = capsys.readouterr().out
    assert 'mpc controller, closed loop' in text and 'muscle hysteresis 0.05' in text
    doc = json.loads((out / 'bound.json').read_text())
    row = run_condition(
        {
            'controller': 'mpc',
            'period_s': 1.0,
            'cycles': 4,
            'seed': 1,
            'settle_cycles': 1,
            'config_dir': CONFIG_DIR,
            'out_dir': None,
            'sim_overrides': {'hysteresis_fraction': 0.05},
        }
    )
    for joint in ('hip', 'knee'):
        assert doc['couple_controller_closed_loop'][joint]['rmse_deg'] == pytest.approx(
            row[f'{joint}_rmse_deg'], rel=1e-12
        )
    assert doc['settings']['hysteresis_fraction'] == 0.05
    assert doc['settings']['controller'] == 'mpc'
    # The hysteresis reaches the schedule's plant: the same knots replay differently
    # on the plant without it.
    from airgait_sim.tracking_bound import cycle_problem, score

    knots = np.array(doc['knots_pa'])
    plain, _, _ = cycle_problem(CONFIG_DIR, 1.0, knot_s=0.1, cycles=1)
    with_h, _, _ = cycle_problem(
        CONFIG_DIR, 1.0, knot_s=0.1, cycles=1, sim_overrides={'hysteresis_fraction': 0.05}
    )
    a, _, _ = score(plain, knots)
    b, _, _ = score(with_h, knots)
    assert a['knee']['rmse_deg'] != pytest.approx(b['knee']['rmse_deg'], rel=1e-3)


def test_cli_reports_bad_settings_in_one_line(tmp_path, capsys):
    from airgait_bringup.cli import main

    assert main(['bound', '--knot-ms', '30', '--out-dir', str(tmp_path / 'b')]) == 1
    assert 'failed: knot_s' in capsys.readouterr().out


def test_smoothness_adds_the_knot_changes_as_residuals(plant):
    n = int(round(0.2 / DT_C))
    t = np.arange(n) * DT_C
    ref = np.column_stack([0.1 * np.sin(2 * math.pi * t / 0.2), 0.3 + 0.0 * t])
    free = PeriodicScheduleProblem(plant, ref, DT_C, 0.05, 2)
    smooth = PeriodicScheduleProblem(plant, ref, DT_C, 0.05, 2, smoothness=4.0)
    x = np.arange(24, dtype=float) / 10.0  # 4 knots x 6 channels, 100 kPa units
    r_free, r_smooth = free.residuals(x), smooth.residuals(x)
    assert r_smooth.size == r_free.size + 24
    assert np.array_equal(r_smooth[: r_free.size], r_free)
    k = x.reshape(4, 6)
    # sqrt(4) x (next knot - this knot), the last wrapping to the first.
    assert r_smooth[r_free.size : r_free.size + 6] == pytest.approx(2.0 * (k[1] - k[0]))
    assert r_smooth[-6:] == pytest.approx(2.0 * (k[0] - k[3]))
