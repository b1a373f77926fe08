"""`airgait bench` on tiny counts: the figures, the table and the JSON have their structure.

Timings are never asserted here (they belong in the bench output); only the shape of the
results, the analysis of a synthetic message stream, and that the numpy baseline
computes the same step as the scalar one.
"""

import json
import os

import numpy as np
import pytest
from conftest import CONFIG_DIR

from airgait_bringup import bench, bench_live, bench_table
from airgait_bringup.cli import build_parser
from airgait_common.config_files import read_yaml

TINY = bench.BenchPlan(
    step_calls=50,
    batch_n=300,
    batch_repeats=2,
    plant_calls=50,
    offline_sim_s=0.2,
    offline_repeats=1,
    mpc_calls=20,
    live_configs=(),
    live_s=1.0,
    live_warmup_s=0.2,
)
STATS = {'median', 'p99', 'min', 'max', 'n'}


@pytest.fixture(scope='module')
def offline_results(tmp_path_factory):
    out = tmp_path_factory.mktemp('bench')
    return bench.run_bench(TINY, str(out), config=CONFIG_DIR, live=False, log=lambda _: None)


def test_model_and_offline_figures_have_their_statistics(offline_results):
    m = offline_results['model']
    for key in ('step_us', 'command_us', 'numpy_step_us', 'batch_steps_per_s', 'plant_step_us'):
        assert set(m[key]) == STATS, key
        assert m[key]['min'] <= m[key]['median'] <= m[key]['p99'] <= m[key]['max']
    assert m['step_us']['n'] == TINY.step_calls
    assert m['batch_steps_per_s']['n'] == TINY.batch_repeats
    assert m['numpy_over_step'] > 0.0
    rt = offline_results['offline']['realtime_factor']
    assert set(rt) == STATS and rt['n'] == TINY.offline_repeats
    assert offline_results['offline']['plant_rate_hz'] == pytest.approx(1000.0)


def test_numpy_baseline_computes_the_same_step(offline_results):
    # The ratio is only meaningful if both versions compute the same pressures.
    assert offline_results['model']['numpy_max_pressure_diff_pa'] < 1e-3


def test_budgets_come_from_the_config(offline_results):
    b = offline_results['budgets']
    assert b['control_period_s']['500'] == pytest.approx(0.002)
    assert b['paper_time_shift_s'] == pytest.approx(0.2)
    regulators = read_yaml(os.path.join(CONFIG_DIR, 'sim_plant_model.yaml'))['regulators']
    assert b['regulator_tau_s'] == pytest.approx(regulators['tau_s'])


def test_table_has_a_verdict_for_every_target(offline_results):
    rows = offline_results['rows']
    targeted = [row for row in rows if row['target']]
    assert {row['figure'].split(':')[0] for row in targeted} == {'model', 'offline'}
    # step, numpy ratio, batch throughput, mode mpc step, real-time factor
    assert len(targeted) == 5
    mpc = offline_results['mpc']
    assert set(mpc['step_us']) == STATS and mpc['steps'] == 20
    assert all(row['verdict'] in ('PASS', 'MISS') for row in targeted)
    text = bench_table.format_table(rows, offline_results['budgets'])
    assert text.startswith('budgets: control period')
    assert '100 ms' in text and '200 ms' in text  # regulator tau, paper's shift
    for row in rows:
        assert row['figure'] in text


def test_json_round_trip(offline_results, tmp_path):
    path = tmp_path / 'bench.json'
    bench.write_json(str(path), offline_results)
    data = json.loads(path.read_text(encoding='utf-8'))
    assert set(data) >= {
        'environment',
        'plan',
        'budgets',
        'targets',
        'model',
        'offline',
        'rows',
        'notes',
    }
    assert data['rows'][0]['figure'] == offline_results['rows'][0]['figure']


def test_analyze_live_on_a_synthetic_stream():
    # 500 Hz commands, each published 0.3 ms after its sample and received 0.1 ms later;
    # one period 1 ms late.
    n = 2001
    t0 = 1_700_000_000_000_000_000
    src = t0 + np.arange(n, dtype=np.int64) * 2_000_000
    src[1000:] += 1_000_000
    commands = np.stack([src - 300_000, src, src + 100_000], axis=1)
    samples = t0 + np.arange(4001, dtype=np.int64) * 1_000_000
    out = bench_live.analyze_live(commands, samples, 500.0)
    assert out['commands'] == n
    assert out['period_dev_ms']['max'] == pytest.approx(1.0)
    assert out['period_dev_ms']['median'] == pytest.approx(0.0)
    assert out['latency_ms']['median'] == pytest.approx(0.4)
    assert out['controller_side_ms']['median'] == pytest.approx(0.3)
    assert out['transport_ms']['median'] == pytest.approx(0.1)
    assert out['joint_states_hz'] == pytest.approx(1000.0)
    assert out['rate_hz'] == pytest.approx((n - 1) / 4.001, rel=1e-6)
    assert out['rate_1s_hz']['median'] == pytest.approx(500.0, abs=1.0)


def test_analyze_live_without_messages_gives_empty_statistics():
    out = bench_live.analyze_live(np.empty((0, 3)), [], 200.0)
    assert out['commands'] == 0 and out['period_dev_ms']['n'] == 0


@pytest.mark.live
@pytest.mark.timeout(180)
def test_one_short_live_run_has_every_figure(tmp_path):
    plan = bench.BenchPlan(
        live_configs=((500.0, 'events', 'joint_states'),), live_s=1.0, live_warmup_s=0.2
    )
    runs = bench_live.live_graph(str(tmp_path), plan, log=lambda _: None)
    assert len(runs) == 1
    run = runs[0]
    assert 'error' not in run, run.get('error')
    assert run['commands'] > 0
    assert (run['executor'], run['trigger']) == ('events', 'joint_states')
    assert set(run['cpu_share']) == {'gait_reference', 'sim_plant', 'couple_controller', 'bench'}
    for key in ('period_dev_ms', 'latency_ms', 'controller_side_ms', 'transport_ms'):
        assert set(run[key]) == STATS
    rows = bench_table.table_rows({'budgets': bench_table.budgets(CONFIG_DIR), 'live': runs})
    verdicts = [row['verdict'] for row in rows if row['target']]
    assert len(verdicts) == 2 and set(verdicts) <= {'PASS', 'MISS'}  # period dev, latency
    assert run['exit_code'] == 0


def test_cli_has_the_bench_options():
    args = build_parser().parse_args(['bench', '--quick', '--results', 'somewhere'])
    assert args.quick and args.results == 'somewhere' and not args.no_live


def test_floor_pair_stands_for_the_shipped_graph(tmp_path):
    from airgait_bringup.bench_floor import FloorBench

    # The floor takes its rates and priorities from what the nodes start with: the spec's
    # default where the shipped file sets nothing (publish_rate_hz), the file's value
    # where it does (realtime_priority).
    def shipped(package, node):
        spec = read_yaml(
            os.path.join(CONFIG_DIR, '..', 'src', package, package, 'params', f'{node}.yaml')
        )
        doc = read_yaml(os.path.join(CONFIG_DIR, f'{node}.yaml'))
        overrides = next(iter(doc.values()))['ros__parameters']
        return lambda key: overrides.get(key, spec[node][key]['default_value'])

    plant = shipped('airgait_sim', 'sim_plant')
    ref = shipped('airgait_control', 'gait_reference')
    ctrl = shipped('airgait_control', 'couple_controller')
    bench_ = FloorBench(str(tmp_path), log=lambda _: None, domain_id=0)
    bench_.config = CONFIG_DIR
    (source,) = bench_.base_specs()
    assert source.options == {
        'role': 'source',
        'joint_rate_hz': plant('publish_rate_hz'),
        'reference_rate_hz': ref('rate_hz'),
        'executor': plant('executor'),
        'realtime_priority': plant('realtime_priority'),
    }
    assert source.options['realtime_priority'] == 30
    answer = bench_.controller_spec(200.0, 'events', 'timer', 'couple')
    assert answer.options['realtime_priority'] == ctrl('realtime_priority')
    assert answer.command()[1:3] == ['-m', 'airgait_bringup.floor']


def _synthetic_run(cpu_share, latency_ms, rate_hz=200.0, joint_hz=1000.0):
    lat = {'median': latency_ms, 'p99': 4 * latency_ms, 'min': 0.0, 'max': 9.0, 'n': 10}
    return {
        'rate_nominal_hz': 200.0,
        'executor': 'events',
        'trigger': 'timer',
        'mode': 'couple',
        'rate_hz': rate_hz,
        'joint_states_hz': joint_hz,
        'reference_hz': 200.0,
        'cpu_share': cpu_share,
        'latency_ms': lat,
        'loadavg_1min': 0.5,
    }


def test_floor_ratios_by_hand():
    from airgait_bringup.bench_floor import floor_ratios, matching_floor

    # Floor: source 0.14 core over 1000 + 200 + 200 msg/s = 100 µs/msg; answer 0.16 core
    # over 1000 + 200 + 2 x 200 msg/s = 100 µs/msg.
    floor = _synthetic_run({'floor_source': 0.14, 'floor_answer': 0.16, 'bench': 0.05}, 0.5)
    floor['mode'] = 'floor'
    # Graph: sim_plant 0.36 core over 1200 msg/s = 300 µs/msg (3x the source), gait_reference
    # 0.04 over 200 = 200 µs/msg (2x), controller 0.32 over 1600 = 200 µs/msg (2x).
    run = _synthetic_run(
        {'sim_plant': 0.36, 'gait_reference': 0.04, 'couple_controller': 0.32, 'bench': 0.05}, 0.75
    )
    assert matching_floor(run, [dict(floor, trigger='joint_states'), floor]) is floor
    fr = floor_ratios(run, floor)
    assert fr['floor_cpu_us_per_msg'] == pytest.approx(
        {'floor_source': 100.0, 'floor_answer': 100.0}
    )
    assert fr['cpu_per_msg_ratio'] == pytest.approx(
        {'sim_plant': 3.0, 'gait_reference': 2.0, 'couple_controller': 2.0}
    )
    assert fr['cpu_cores'] == pytest.approx(0.72) and fr['floor_cpu_cores'] == pytest.approx(0.3)
    assert fr['cpu_ratio'] == pytest.approx(2.4)
    assert fr['latency_median_ratio'] == pytest.approx(1.5)
    assert fr['latency_p99_ratio'] == pytest.approx(1.5)
    run['vs_floor'] = fr
    for st in (
        'period_dev_ms',
        'controller_side_ms',
        'transport_ms',
        'rate_1s_hz',
        'sleep_lateness_ms',
    ):
        run[st] = floor[st] = run['latency_ms']
    run.update(nominal_period_ms=5.0, machine_busy_cores=1.0, other_load_cores=0.2)
    rows = bench_table.table_rows(
        {'budgets': bench_table.budgets(CONFIG_DIR), 'floor': [floor], 'live': [run]}
    )
    verdicts = {row['figure']: row['verdict'] for row in rows}
    # 2.4x the floor and 72 % of a core: both CPU targets missed; latency 1.5x: met.
    assert verdicts['live 200 Hz timer/events: CPU / floor'] == 'MISS'
    assert verdicts['live 200 Hz timer/events: e2e latency / floor'] == 'PASS'
    assert 'floor 200 Hz timer/events: CPU' in verdicts


def test_live_configurations_group_by_joint_states_rate():
    from airgait_bringup.bench_floor import floor_configs

    configs = (
        (200.0, 'events', 'timer'),
        (200.0, 'events', 'joint_states', 'couple', 200.0),
        (500.0, 'events', 'timer', 'mpc'),
    )
    fields = [bench_live.config_fields(c) for c in configs]
    assert fields == [
        (200.0, 'events', 'timer', 'couple', None),
        (200.0, 'events', 'joint_states', 'couple', 200.0),
        (500.0, 'events', 'timer', 'mpc', None),
    ]
    groups = bench_live.by_joint_rate(fields, lambda c: c[4])
    assert [(hz, len(items)) for hz, items in groups] == [(None, 2), (200.0, 1)]
    # One floor per rate, executor, trigger and joint_states rate; the mode has none.
    assert floor_configs(configs) == [
        (200.0, 'events', 'timer', None),
        (200.0, 'events', 'joint_states', 200.0),
        (500.0, 'events', 'timer', None),
    ]
    failed = bench_live.failed_run(200, 'events', 'timer', 'floor', 200.0, RuntimeError('x'))
    rows = bench_table.table_rows({'budgets': bench_table.budgets(CONFIG_DIR), 'floor': [failed]})
    assert rows[-1]['verdict'] == 'FAIL' and 'js 200 Hz' in rows[-1]['figure']
