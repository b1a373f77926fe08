"""The `airgait bench` table: budgets, targets, one row per figure and the notes under it."""

import math
import os

import numpy as np

from airgait_bringup.bench_live import RATES_HZ
from airgait_common.config_files import read_yaml

# The figures are judged against these on the 2-core machine the stack is developed on.
TARGET_STEP_US = 25.0
TARGET_NUMPY_RATIO = 5.0
TARGET_REALTIME = 30.0
TARGET_BATCH_STEPS_PER_S = 1.0e6
TARGET_RATE_HZ = 500.0
TARGET_PERIOD_DEV_P99_MS = 0.5
TARGET_LATENCY_MEDIAN_MS = 0.5
TARGET_LATENCY_P99_MS = 2.0
TARGET_MPC_STEP_P99_US = 2500.0
# The graph against the rclpy floor at 200 Hz (same run, same traffic).
TARGET_FLOOR_CPU_RATIO = 2.0
TARGET_GRAPH_CPU_CORES = 0.4
TARGET_FLOOR_LATENCY_RATIO = 1.5
FLOOR_TARGET_RATE_HZ = 200.0
PAPER_TIME_SHIFT_S = 0.2  # the paper's measured lag of the leg behind the reference


def budgets(config):
    """The time budgets the figures are compared against, s."""
    regulators = read_yaml(os.path.join(config, 'sim_plant_model.yaml'))['regulators']
    return {
        'control_period_s': {f'{r:g}': 1.0 / r for r in RATES_HZ},
        'regulator_tau_s': float(regulators['tau_s']),
        'regulator_dead_time_s': float(regulators['dead_time_s']),
        'paper_time_shift_s': PAPER_TIME_SHIFT_S,
    }


def _row(figure, unit, st=None, target='', verdict='', note='', **values):
    row = {'figure': figure, 'unit': unit, 'target': target, 'verdict': verdict, 'note': note}
    for key in ('median', 'p99', 'min', 'max'):
        row[key] = (st or {}).get(key, values.get(key))
    return row


def _verdict(ok):
    return 'PASS' if ok else 'MISS'


def table_rows(results):
    """The rows of the bench table (dicts with figure, stats, target, verdict, note)."""
    rows = []
    b = results['budgets']
    period_200_us = b['control_period_s']['200'] * 1e6
    m = results.get('model')
    if m:
        step = m['step_us']
        rows.append(
            _row(
                'model: control step (step)',
                'µs',
                step,
                f'median <= {TARGET_STEP_US:g}',
                _verdict(step['median'] <= TARGET_STEP_US),
                f'{100 * step["median"] / period_200_us:.2f} % of the 5 ms period',
            )
        )
        rows.append(_row('model: command() (step + lag lead)', 'µs', m['command_us']))
        if m.get('plan_command_us', {}).get('n'):
            rows.append(
                _row(
                    'model: mode plan command() (couple law + plan + LQR)',
                    'µs',
                    m['plan_command_us'],
                    note=f'{100 * m["plan_command_us"]["median"] / period_200_us:.2f}'
                    ' % of the 5 ms period',
                )
            )
        rows.append(
            _row(
                'model: numpy per step (step_batch N=1)',
                'µs',
                m['numpy_step_us'],
                note=f'same pressures within {m["numpy_max_pressure_diff_pa"]:.1e} Pa',
            )
        )
        rows.append(
            _row(
                'model: numpy-per-step / step',
                'x',
                median=m['numpy_over_step'],
                target=f'>= {TARGET_NUMPY_RATIO:g}',
                verdict=_verdict(m['numpy_over_step'] >= TARGET_NUMPY_RATIO),
            )
        )
        batch = m['batch_steps_per_s']
        rows.append(
            _row(
                f'model: step_batch, N = {m["batch_n"]:.0e}',
                'steps/s',
                batch,
                f'>= {TARGET_BATCH_STEPS_PER_S:.0e}',
                _verdict(batch['median'] >= TARGET_BATCH_STEPS_PER_S),
                'min/median/max over repeats',
            )
        )
        rows.append(
            _row(
                f'model: plant step ({m["plant_method"]})',
                'µs',
                m['plant_step_us'],
                note='1 ms plant step',
            )
        )
    mp = results.get('mpc')
    if mp:
        st = mp['step_us']
        rows.append(
            _row(
                'model: mode mpc command(), 1 s-cycle walk (wall)',
                'µs',
                st,
                f'p99 <= {TARGET_MPC_STEP_P99_US:g}',
                _verdict(st['p99'] <= TARGET_MPC_STEP_P99_US),
                f'{mp["steps"]} steps; CPU median {mp["step_cpu_us"]["median"]:.0f}, '
                f'p99 {mp["step_cpu_us"]["p99"]:.0f} µs',
            )
        )
        rows.append(
            _row(
                'model: mode mpc OSQP solve',
                'µs',
                mp['solve_us'],
                note=f'iterations median {mp["iterations"]["median"]:.0f}, '
                f'max {mp["iterations"]["max"]:.0f}',
            )
        )
    o = results.get('offline')
    if o:
        rt = o['realtime_factor']
        rows.append(
            _row(
                f'offline: lockstep harness {o["plant_rate_hz"]:g} Hz plant / '
                f'{o["control_rate_hz"]:g} Hz ctrl',
                'x real time',
                rt,
                f'>= {TARGET_REALTIME:g}',
                _verdict(rt['median'] >= TARGET_REALTIME),
                f'{o["sim_s"]:g} s simulated per run, min/median/max over runs',
            )
        )
    rows += _floor_rows(results.get('floor', []))
    for run in results.get('live', []):
        label = _label('live', run)
        if run.get('mode', 'couple') != 'couple':
            label += f' mode {run["mode"]}'
        if 'error' in run:
            rows.append(_row(label, '', verdict='FAIL', note=run['error'].splitlines()[0]))
            continue
        cpu = run['cpu_share']
        cpu_text = ', '.join(
            f'{k.replace("couple_controller", "ctrl")} {100 * v:.0f}' for k, v in cpu.items()
        )
        rows.append(
            _row(
                f'{label}: rate',
                'Hz',
                run['rate_1s_hz'],
                median=run['rate_hz'],
                note=f'overall {run["rate_hz"]:.1f} Hz (min/max over 1 s); '
                f'joint_states {run["joint_states_hz"]:.0f} Hz',
            )
        )
        dev = run['period_dev_ms']
        is_target = run['rate_nominal_hz'] == TARGET_RATE_HZ
        rows.append(
            _row(
                f'{label}: period deviation',
                'ms',
                dev,
                f'p99 <= {TARGET_PERIOD_DEV_P99_MS:g}' if is_target else '',
                _verdict(dev['p99'] <= TARGET_PERIOD_DEV_P99_MS) if is_target else '',
                f'period {run["nominal_period_ms"]:g} ms; a plain 1 ms sleep here '
                f'wakes late by p99 {run["sleep_lateness_ms"]["p99"]:.2f} ms',
            )
        )
        lat = run['latency_ms']
        ok = lat['median'] <= TARGET_LATENCY_MEDIAN_MS and lat['p99'] <= TARGET_LATENCY_P99_MS
        rows.append(
            _row(
                f'{label}: e2e latency',
                'ms',
                lat,
                f'median <= {TARGET_LATENCY_MEDIAN_MS:g}, p99 <= {TARGET_LATENCY_P99_MS:g}',
                _verdict(ok),
                f'median: sample -> publish {run["controller_side_ms"]["median"]:.2f}'
                f' + DDS {run["transport_ms"]["median"]:.2f}',
            )
        )
        rows.append(
            _row(
                f'{label}: CPU',
                '% core',
                note=f'{cpu_text}; machine busy '
                f'{run["machine_busy_cores"]:.2f} cores, other load '
                f'{run["other_load_cores"]:.2f}',
            )
        )
        if run.get('vs_floor'):
            rows += _vs_floor_rows(label, run)
    return rows


def _label(kind, run):
    """``live 200 Hz timer/events``, plus ``js 200 Hz`` when the run set sim_plant's rate."""
    label = f'{kind} {run["rate_nominal_hz"]:g} Hz {run["trigger"]}/{run["executor"]}'
    joint_hz = run.get('joint_states_set_hz')
    return label + (f' js {joint_hz:g} Hz' if joint_hz is not None else '')


def _short(name):
    return (
        name.replace('couple_controller', 'ctrl')
        .replace('gait_reference', 'gait_ref')
        .replace('floor_', '')
    )


def _floor_rows(floor_runs):
    """Rows of the rclpy floor's own runs: latency and CPU."""
    from airgait_bringup.bench_floor import cpu_us_per_message

    rows = []
    for run in floor_runs:
        label = _label('floor', run)
        if 'error' in run:
            rows.append(_row(label, '', verdict='FAIL', note=run['error'].splitlines()[0]))
            continue
        rows.append(
            _row(
                f'{label}: e2e latency',
                'ms',
                run['latency_ms'],
                note=f'rate {run["rate_hz"]:.1f} Hz, joint_states '
                f'{run["joint_states_hz"]:.0f} Hz; sample -> publish '
                f'{run["controller_side_ms"]["median"]:.2f} + DDS '
                f'{run["transport_ms"]["median"]:.2f}',
            )
        )
        per_msg = cpu_us_per_message(run)
        text = ', '.join(
            f'{_short(k)} {100 * v:.0f} % ({per_msg[k]:.0f} µs/msg)'
            for k, v in run['cpu_share'].items()
            if k in per_msg
        )
        rows.append(
            _row(
                f'{label}: CPU',
                '% core',
                median=100 * sum(run['cpu_share'][k] for k in per_msg),
                note=f'{text}; load average {run["loadavg_1min"]:.2f}',
            )
        )
    return rows


def _vs_floor_rows(label, run):
    """The graph run's CPU and latency as ratios to the floor run of its configuration."""
    fr = run['vs_floor']
    at_target = run['rate_nominal_hz'] == FLOOR_TARGET_RATE_HZ
    per_msg = ', '.join(
        f'{_short(k)} {fr["cpu_us_per_msg"][k]:.0f} µs/msg ({v:.1f}x)'
        for k, v in fr['cpu_per_msg_ratio'].items()
    )
    floor_msg = ', '.join(f'{_short(k)} {v:.0f}' for k, v in fr['floor_cpu_us_per_msg'].items())
    ok = fr['cpu_ratio'] <= TARGET_FLOOR_CPU_RATIO and fr['cpu_cores'] <= TARGET_GRAPH_CPU_CORES
    rows = [
        _row(
            f'{label}: CPU / floor',
            'x',
            median=fr['cpu_ratio'],
            target=(
                f'<= {TARGET_FLOOR_CPU_RATIO:g}, graph <= '
                f'{100 * TARGET_GRAPH_CPU_CORES:.0f} % core'
            )
            if at_target
            else '',
            verdict=_verdict(ok) if at_target else '',
            note=f'graph {100 * fr["cpu_cores"]:.0f} % core, floor '
            f'{100 * fr["floor_cpu_cores"]:.0f} %; per message {per_msg}; floor '
            f'{floor_msg} µs/msg',
        )
    ]
    lat_ok = fr['latency_median_ratio'] <= TARGET_FLOOR_LATENCY_RATIO
    rows.append(
        _row(
            f'{label}: e2e latency / floor',
            'x',
            median=fr['latency_median_ratio'],
            p99=fr['latency_p99_ratio'],
            target=f'median <= {TARGET_FLOOR_LATENCY_RATIO:g}' if at_target else '',
            verdict=_verdict(lat_ok) if at_target else '',
            note=f'graph median {run["latency_ms"]["median"]:.2f} ms, p99 '
            f'{run["latency_ms"]["p99"]:.2f} ms; load average '
            f'{run["loadavg_1min"]:.2f}',
        )
    )
    return rows


def _fmt(value):
    if value is None:
        return ''
    if isinstance(value, float) and math.isnan(value):
        return 'n/a'
    a = abs(value)
    if a >= 1e5:
        return f'{value:.3g}'
    if a >= 100:
        return f'{value:.0f}'
    if a >= 10:
        return f'{value:.1f}'
    return f'{value:.2f}'


def format_table(rows, budget):
    """The printed table: budgets first, then one line per figure."""
    periods = ', '.join(f'{1e3 * v:g} ms ({k} Hz)' for k, v in budget['control_period_s'].items())
    head = [
        f'budgets: control period {periods}; regulator time constant '
        f'{1e3 * budget["regulator_tau_s"]:g} ms (dead time '
        f"{1e3 * budget['regulator_dead_time_s']:g} ms); paper's time shift "
        f'{1e3 * budget["paper_time_shift_s"]:g} ms'
    ]
    cols = ('figure', 'median', 'p99', 'min', 'max', 'unit', 'target', 'verdict', 'note')
    cells = [
        [
            row['figure'],
            *(_fmt(row[k]) for k in ('median', 'p99', 'min', 'max')),
            row['unit'],
            row['target'],
            row['verdict'],
            row['note'],
        ]
        for row in rows
    ]
    widths = [max([len(c)] + [len(r[i]) for r in cells]) for i, c in enumerate(cols)]
    right = {1, 2, 3, 4}

    def line(values):
        parts = [
            v.rjust(w) if i in right else v.ljust(w)
            for i, (v, w) in enumerate(zip(values, widths, strict=True))
        ]
        return '  '.join(parts).rstrip()

    out = head + [line(cols), line(['-' * w for w in widths])]
    out += [line(r) for r in cells]
    return '\n'.join(out)


def closing_notes(results):
    """What bounds the live figures, from the measurements themselves."""
    notes = []
    live = [r for r in results.get('live', []) if 'error' not in r]
    if not live:
        return notes
    other = [r['other_load_cores'] for r in live]
    busy = [r['machine_busy_cores'] for r in live]
    late = [r['sleep_lateness_ms']['p99'] for r in live]
    notes.append(
        f'load: the live runs shared this {os.cpu_count()}-core machine with other '
        f'work taking {min(other):.2f}-{max(other):.2f} cores (machine busy '
        f'{min(busy):.2f}-{max(busy):.2f} cores, load average up to '
        f'{max(r["loadavg_1min"] for r in live):.1f})'
    )
    notes.append(
        f'scheduling floor: a plain Python thread sleeping 1 ms in the bench woke '
        f'up late by p99 {min(late):.2f}-{max(late):.2f} ms during the runs: that is '
        f'what this machine gives a waiting process under this load, whatever the '
        f'executor, against a {TARGET_PERIOD_DEV_P99_MS:g} ms p99 target'
    )
    per_step = [
        f'{r["trigger"]}/{r["executor"]} '
        f'{1e6 * r["cpu_share"]["couple_controller"] / max(r["rate_hz"], 1.0):.0f} µs'
        for r in live
        if r['rate_nominal_hz'] == TARGET_RATE_HZ
        and 'couple_controller' in r['cpu_share']
        and r.get('joint_states_set_hz') is None
    ]
    if per_step:
        law = results.get('model', {}).get('command_us', {}).get('median', float('nan'))
        notes.append(
            f'controller CPU per step at {TARGET_RATE_HZ:g} Hz (all its callbacks: '
            f'1 kHz joint_states, gait_reference, the step): {", ".join(per_step)}; '
            f'the control law (command()) is {law:.0f} µs of it, the rest is rclpy '
            'and DDS (executor, two messages built and published per step)'
        )
    timer = [r for r in live if r['trigger'] == 'timer']
    if timer:
        side = np.median([r['controller_side_ms']['median'] for r in timer])
        notes.append(
            f'trigger timer: a command uses the latest sample, so its latency '
            f"includes the sample's age at the tick (up to one joint_states "
            f'interval, 1 ms at 1 kHz): sample -> publish median {side:.2f} ms; '
            f'trigger joint_states computes as a sample arrives'
        )

    def published_hz(r):
        return r.get('joint_states_set_hz') or 1000.0

    slow = [r for r in live if r['joint_states_hz'] < 0.95 * published_hz(r)]
    if slow:
        notes.append(
            f'sim_plant published joint_states below 95 % of its rate in {len(slow)} of '
            f'{len(live)} runs ('
            + ', '.join(f'{r["joint_states_hz"]:.0f} of {published_hz(r):.0f} Hz' for r in slow)
            + '; its timer misses ticks when it is not scheduled in time)'
        )
    return notes
