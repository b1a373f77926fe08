"""`airgait experiment` on the offline harness: the paper's ordering, targets, outputs."""

import csv
import json
import math

import pytest
from conftest import CONFIG_DIR, flat

from airgait_bringup import experiment
from airgait_bringup.experiment import check_targets, metrics_row, run_condition, run_sweep

SEED = 3


def _spec(controller, period_s, cycles=2, **extra):
    return dict(
        controller=controller,
        period_s=period_s,
        cycles=cycles,
        seed=SEED,
        settle_cycles=1,
        config_dir=CONFIG_DIR,
        out_dir=None,
        **extra,
    )


@pytest.fixture(scope='module')
def short_sweep():
    """Couple and co-contraction at 2 s and 1 s, two evaluated cycles each (~3 s)."""
    rows = run_sweep(
        ('cocontraction', 'couple'),
        (2.0, 1.0),
        cycles=2,
        seed=SEED,
        config_dir=CONFIG_DIR,
        jobs=1,
        progress=False,
    )
    return {(r['controller'], r['period_s']): r for r in rows}


def _joints(row, key):
    return [row[f'{j}_{key}'] for j in ('hip', 'knee')]


def test_couple_tracks_better_than_cocontraction_at_2s(short_sweep):
    couple, base = short_sweep['couple', 2.0], short_sweep['cocontraction', 2.0]
    for c, b in zip(_joints(couple, 'rmse_deg'), _joints(base, 'rmse_deg'), strict=True):
        assert 2.0 * c < b, (couple, base)
    for c, b in zip(_joints(couple, 'time_shift_ms'), _joints(base, 'time_shift_ms'), strict=True):
        assert 3.0 * abs(c) < b, (couple, base)


def test_each_controller_is_within_bounds_a_broken_one_misses(short_sweep):
    """Bounds from the working controllers at 2 s; a vented, frozen or reversed controller
    gives a large knee RMSE or a negative / > 0.2 s shift on this plant (checked below)."""
    couple_2, base_2 = short_sweep['couple', 2.0], short_sweep['cocontraction', 2.0]
    assert max(_joints(couple_2, 'rmse_deg')) < 2.0, couple_2
    assert max(abs(s) for s in _joints(couple_2, 'time_shift_ms')) < 40.0, couple_2
    assert couple_2['estop'] is None and couple_2['watchdog_trips'] == 0
    # The baseline walks but lags, as the paper says of it.
    assert max(_joints(base_2, 'rmse_deg')) < 10.0, base_2
    assert all(30.0 < s < 200.0 for s in _joints(base_2, 'time_shift_ms')), base_2


def test_an_emergency_stop_in_the_loop_is_in_the_row(short_sweep):
    """At the 1 s cycle the couple law overshoots the hip's soft limit (-20 deg) under the
    bridge's rules: the e-stop vents the leg for the rest of the run, and the row says so."""
    row = short_sweep['couple', 1.0]
    assert row['estop'] is not None and 'soft limits' in row['estop'], row
    assert row['knee_rmse_deg'] > 10.0  # a vented leg does not walk


class _Vented:
    """A broken controller that never pressurises anything."""

    def __init__(self, law):
        self.law = law

    def reset(self):
        self.law.reset()

    def command(self, dt, *args):
        return self.law.command(dt, *args)._replace(pressures=(0.0,) * 6)


class _Reversed(_Vented):
    """A broken controller: right pressures, wrong muscles."""

    def command(self, dt, *args):
        out = self.law.command(dt, *args)
        return out._replace(pressures=tuple(reversed(out.pressures)))


@pytest.mark.parametrize('broken', [_Vented, _Reversed])
@pytest.mark.parametrize('controller', ['couple', 'cocontraction'])
def test_the_bounds_fail_a_broken_controller(controller, broken, monkeypatch):
    make = experiment.make_law

    def broken_law(*args, **kwargs):
        law, plant, params = make(*args, **kwargs)
        return broken(law), plant, params

    monkeypatch.setattr(experiment, 'make_law', broken_law)
    row = run_condition(_spec(controller, 2.0))
    shifts = _joints(row, 'time_shift_ms')
    knee_ok = row['knee_rmse_deg'] < (2.0 if controller == 'couple' else 10.0)
    lag_ok = all(
        s is not None and (abs(s) < 40.0 if controller == 'couple' else 30.0 < s < 200.0)
        for s in shifts
    )
    assert not (knee_ok and lag_ok), row


def test_the_mono_articular_condition_runs_the_couple_law_without_the_pair():
    row = run_condition(_spec('couple_mono', 2.0, cycles=1))
    assert row['controller'] == 'couple_mono'
    law, _, params = experiment.make_law(CONFIG_DIR, 'couple_mono')
    assert params['use_biarticular'] is False and law.settings.use_biarticular is False
    law, _, params = experiment.make_law(CONFIG_DIR, 'cocontraction')
    assert type(law).__name__ == 'CoContractionLaw' and params['mode'] == 'cocontraction'


def test_rows_do_not_depend_on_the_worker_count():
    kwargs = dict(cycles=1, seed=SEED, config_dir=CONFIG_DIR, progress=False)
    one = run_sweep(('couple', 'cocontraction'), (1.0,), jobs=1, **kwargs)
    two = run_sweep(('couple', 'cocontraction'), (1.0,), jobs=2, **kwargs)
    assert one == two
    assert [r['controller'] for r in one] == ['couple', 'cocontraction']


def _row(controller, period, hip_rmse, knee_rmse, hip_shift, knee_shift):
    m = {
        'hip': {'rmse_deg': hip_rmse, 'time_shift_ms': hip_shift, 'peak_excursion_error_pct': 0.0},
        'knee': {
            'rmse_deg': knee_rmse,
            'time_shift_ms': knee_shift,
            'peak_excursion_error_pct': 0.0,
        },
        'peak_pressure_pa': 4.0e5,
        'rms_pressure_pa': 2.0e5,
        'clamped_step_share': 0.25,
        'clipped_step_share': 0.5,
    }
    return metrics_row(controller, period, m, cycles=4, seed=1, source='harness')


def test_metrics_row_units():
    row = _row('couple', 2.0, 1.0, 2.0, 10.0, -5.0)
    assert row['speed_m_s'] == 0.70
    assert row['peak_pressure_kpa'] == 400.0 and row['rms_pressure_kpa'] == 200.0
    assert row['clamped_step_pct'] == 25.0 and row['clipped_step_pct'] == 50.0
    assert row['knee_time_shift_ms'] == -5.0


def test_target_checks_on_hand_made_rows():
    rows = [
        _row('couple', 1.0, 2.9, 3.1, 10.0, -29.0),
        _row('cocontraction', 1.0, 9.0, 9.0, 60.0, 100.0),
        _row('couple', 2.0, 1.0, 1.0, 41.0, 0.0),
    ]
    checks = {(c['target'].split(':')[1].strip(), c['joint']): c for c in check_targets(rows)}
    assert checks['RMSE <= 3 deg', 'hip']['met']
    assert not checks['RMSE <= 3 deg', 'knee']['met']
    assert checks['|time shift| <= 30 ms', 'knee']['met']  # |-29| <= 30
    ratio = checks['co-contraction |shift| / couple |shift| >= 5', 'hip']
    assert ratio['value'] == pytest.approx(6.0) and ratio['met']
    ratio = checks['co-contraction |shift| / couple |shift| >= 5', 'knee']
    assert ratio['value'] == pytest.approx(100.0 / 29.0) and not ratio['met']
    assert not checks['|time shift| <= 40 ms (paper', 'hip']['met']
    # A couple shift of 0 does not divide by zero: it is floored at 1 ms.
    assert checks['|time shift| <= 40 ms (paper', 'knee']['met']
    rows[0]['hip_time_shift_ms'] = 0.0
    ratio = [c for c in check_targets(rows) if 'co-contraction' in c['target']][0]
    assert ratio['value'] == pytest.approx(60.0)
    # Targets whose conditions did not run are left out.
    assert check_targets(rows[2:])[0]['target'].startswith('2 s cycle')
    # couple_plan rows are checked on their own, under their own name.
    plan = _row('couple_plan', 1.0, 1.0, 1.5, -4.0, -5.0)
    plan_checks = [c for c in check_targets(rows + [plan]) if 'couple_plan' in c['target']]
    assert len(plan_checks) == 10 and all(c['met'] for c in plan_checks)
    # The targets on the loop with the bridge's rules: couple at 2 s within 1 deg, 20 ms.
    loop = {
        (c['target'], c['joint']): c
        for c in check_targets(rows)
        if c['target'].startswith('2 s cycle, couple: ')
    }
    assert loop['2 s cycle, couple: RMSE <= 1 deg', 'hip']['met']
    assert not loop['2 s cycle, couple: |time shift| <= 20 ms', 'hip']['met']  # 41 ms
    assert loop['2 s cycle, couple: |time shift| <= 20 ms', 'knee']['met']
    ratio = [c for c in plan_checks if 'co-contraction' in c['target']]
    assert [c['value'] for c in ratio] == pytest.approx([60.0 / 4.0, 100.0 / 5.0])
    plan['knee_rmse_deg'] = 3.2
    assert not [c for c in check_targets([plan]) if c['joint'] == 'knee'][0]['met']


def test_command_writes_table_json_and_plots(tmp_path, capsys):
    from airgait_bringup.cli import main

    status = main(
        [
            'experiment',
            '--out-dir',
            str(tmp_path),
            '--controllers',
            'couple',
            'cocontraction',
            '--periods',
            '1',
            '--cycles',
            '1',
            '--jobs',
            '1',
            '--quiet',
        ]
    )
    assert status == 0
    out = capsys.readouterr().out
    assert 'couple' in out and 'targets:' in out
    with open(tmp_path / 'table.csv', newline='') as handle:
        table = list(csv.DictReader(handle))
    assert [r['controller'] for r in table] == ['couple', 'cocontraction']
    assert set(experiment.ROW_FIELDS) == set(table[0])
    doc = json.loads((tmp_path / 'results.json').read_text())
    assert len(doc['rows']) == 2 and doc['targets']
    assert all(math.isfinite(r['hip_rmse_deg']) for r in doc['rows'])
    for name in ('couple_1s.png', 'cocontraction_1s.png'):
        assert (tmp_path / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    text = (tmp_path / 'table.txt').read_text()
    assert 'hip RMSE' in text and '1 s cycle, couple: RMSE <= 3 deg' in text


def test_mpc_rows_are_checked_at_every_cycle_and_amplitude():
    rows = [_row('mpc', 1.0, 1.4, 1.9, 14.0, -15.0), _row('mpc', 2.0, 1.6, 1.0, 3.0, 2.0)]
    rows[1]['amplitude_scale'] = 0.6
    checks = [
        c
        for c in check_targets(rows)
        if c['target'].endswith(('deg', 'ms')) and ', mpc' in c['target']
    ]
    assert len(checks) == 8
    by = {(c['target'], c['joint']): c['met'] for c in checks}
    assert by['1 s cycle, amplitude 1, mpc: RMSE <= 1.5 deg', 'hip']
    assert by['1 s cycle, amplitude 1, mpc: RMSE <= 2 deg', 'knee']
    assert by['1 s cycle, amplitude 1, mpc: |time shift| <= 15 ms', 'knee']  # |-15|
    assert not by['2 s cycle, amplitude 0.6, mpc: RMSE <= 1.5 deg', 'hip']


def test_vent_wrapper_vents_then_resets_the_law():
    from airgait_bringup.robustness import VentingLaw

    class Law:
        def __init__(self):
            self.calls = []

        def command(self, dt, *args):
            from airgait_control.model.couple_law import ControlOutput

            return ControlOutput(
                (1e5,) * 6, (0.0,) * 6, (0.0,) * 6, (False,) * 6, 0.0, 0.0, 0.0, 0.0, False
            )

        def reset(self):
            self.calls.append('reset')

        def reset_regulators(self, p):
            self.calls.append(('regulators', p))

    now = [0.0]
    law = Law()
    vented = VentingLaw(law, 1.0, 0.08, lambda: now[0])
    standing = flat(*(0.0,) * 8)
    assert vented.command(0.005, *standing).pressures == (1e5,) * 6
    now[0] = 1.05
    assert vented.command(0.005, *standing).pressures == (0.0,) * 6
    now[0] = 1.081
    assert vented.command(0.005, *standing).pressures == (1e5,) * 6
    assert law.calls == [('regulators', 0.0), 'reset']
