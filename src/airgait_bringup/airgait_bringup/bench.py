"""`airgait bench`: what the control stack costs, measured against its budgets.

Four parts, each figure a distribution (median and p99 over calls or messages, or
min/median/max over repeated runs), printed as one table and written to ``bench.json``:

1. **Model cost** (ROS-free, this process): one control step
   (:meth:`CoupleControlLaw.step`: couples, six contractions, allocation, six inversions)
   and :meth:`~CoupleControlLaw.command` in µs per call; the batch API
   (:meth:`~CoupleControlLaw.step_batch`) in steps/s; one plant step in µs.  The
   "numpy per step" baseline is ``step_batch`` on one state (arrays built from the floats
   on every call), i.e. the same step written with numpy arrays instead of scalar math.
2. **Offline simulation speed**: simulated seconds per wall second of the lockstep
   harness (1 kHz plant, 200 Hz control).
3. **rclpy floor**: two minimal processes (:mod:`airgait_bringup.floor`) exchanging the
   graph's control traffic at its rates, QoS, executor and scheduling, measured exactly as
   the graph is (part 4), right before the graph at each of its configurations.
4. **Live graph**: gait_reference and sim_plant, then couple_controller restarted per
   configuration (rate x executor x trigger), each its own process as ``airgait demo``
   runs them, on a ROS domain of its own.  This process reads ``pressure_command`` (and
   ``joint_states``) with DDS timestamps: the command's header carries the stamp of the
   joint_states sample it was computed from, so ``DDS receipt here - header.stamp`` is the
   end-to-end latency across processes (one machine, one clock), split at the command's
   publication; the source timestamps of the commands give the controller's period.
   CPU shares come from ``/proc/<pid>/stat``, the machine's busy time from ``/proc/stat``.
   Each graph run is set against the floor run of its configuration
   (:func:`~airgait_bringup.bench_floor.floor_ratios`): CPU per message of each process,
   the graph's total CPU and its latency, as ratios next to the absolute figures.

The parts are :mod:`airgait_bringup.bench_model` (1, 2), :mod:`airgait_bringup.bench_floor`
(3), :mod:`airgait_bringup.bench_live` (4) and :mod:`airgait_bringup.bench_table` (budgets,
targets, the table); timing helpers are :mod:`airgait_bringup.bench_timing`.

Timings are machine- and load-dependent: the table says what else the machine was
running during the live runs.  Nothing here is a test; ``tests/test_bench.py`` only
checks the structure on tiny counts.
"""

import dataclasses
import datetime
import gc
import json
import math
import os
import platform
import sys
import time

import numpy as np

from airgait_bringup.bench_floor import floor_ratios, interleaved, matching_floor
from airgait_bringup.bench_live import EXECUTORS, RATES_HZ, TRIGGERS
from airgait_bringup.bench_model import model_costs, offline_speed
from airgait_bringup.bench_mpc import mpc_costs
from airgait_bringup.bench_table import (
    TARGET_BATCH_STEPS_PER_S,
    TARGET_LATENCY_MEDIAN_MS,
    TARGET_LATENCY_P99_MS,
    TARGET_MPC_STEP_P99_US,
    TARGET_NUMPY_RATIO,
    TARGET_PERIOD_DEV_P99_MS,
    TARGET_REALTIME,
    TARGET_STEP_US,
    budgets,
    closing_notes,
    format_table,
    table_rows,
)


@dataclasses.dataclass(frozen=True)
class BenchPlan:
    """How much to measure (counts, durations, live configurations)."""

    step_calls: int = 20000
    batch_n: int = 100000
    batch_repeats: int = 5
    plant_calls: int = 20000
    offline_sim_s: float = 10.0
    offline_repeats: int = 3
    mpc_calls: int = 1500
    live_configs: tuple = tuple(
        (r, e, t) for t in TRIGGERS for e in EXECUTORS for r in RATES_HZ
    ) + (
        (200.0, 'events', 'timer', 'mpc'),
        # joint_states at the control's rate: sim_plant still steps the plant, its guard
        # and interlocks at 1 kHz and publishes at 200 Hz; the controller steps on each
        # sample.
        (200.0, 'events', 'joint_states', 'couple', 200.0),
    )
    live_s: float = 10.0
    live_warmup_s: float = 1.0

    @classmethod
    def quick(cls):
        """A ~30 s smoke run: small counts, three short live runs at 500 Hz."""
        return cls(
            step_calls=3000,
            batch_n=10000,
            batch_repeats=3,
            plant_calls=3000,
            offline_sim_s=2.0,
            offline_repeats=1,
            mpc_calls=200,
            live_configs=(
                (500.0, 'single_threaded', 'timer'),
                (500.0, 'events', 'timer'),
                (500.0, 'events', 'joint_states'),
                (200.0, 'events', 'timer', 'mpc'),
                (200.0, 'events', 'joint_states', 'couple', 200.0),
            ),
            live_s=3.0,
            live_warmup_s=0.5,
        )


def environment():
    """What machine and software the figures come from."""
    meta = {
        'python': sys.version.split()[0],
        'numpy': np.__version__,
        'machine': platform.machine(),
        'cpu_count': os.cpu_count(),
        'loadavg_start': os.getloadavg(),
        'utc': datetime.datetime.now(datetime.UTC).isoformat(timespec='seconds'),
    }
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as handle:
            for text in handle:
                if text.startswith('model name'):
                    meta['cpu'] = text.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        from importlib.metadata import version

        meta['rclpy'] = version('rclpy')
    except Exception:  # noqa: BLE001 - informational only
        pass
    return meta


def run_bench(plan, out_dir, *, config=None, live=True, log=print):
    """Measure everything in ``plan``; return the results dict (also with its table rows)."""
    from airgait_common.config_files import config_dir

    config = config or config_dir()
    results = {
        'environment': environment(),
        'plan': dataclasses.asdict(plan),
        'budgets': budgets(config),
        'targets': {
            'step_median_us': TARGET_STEP_US,
            'numpy_ratio': TARGET_NUMPY_RATIO,
            'offline_realtime': TARGET_REALTIME,
            'batch_steps_per_s': TARGET_BATCH_STEPS_PER_S,
            'period_dev_p99_ms_at_500hz': TARGET_PERIOD_DEV_P99_MS,
            'latency_median_ms': TARGET_LATENCY_MEDIAN_MS,
            'latency_p99_ms': TARGET_LATENCY_P99_MS,
            'mpc_step_p99_us': TARGET_MPC_STEP_P99_US,
        },
    }
    t0 = time.monotonic()
    log('model cost ...')
    gc.collect()
    results['model'] = model_costs(config, plan)
    log('offline simulation speed ...')
    results['offline'] = offline_speed(config, plan)
    log('mode mpc along a walk ...')
    results['mpc'] = mpc_costs(config, plan)
    if live:
        log('rclpy floor and live graph, configuration by configuration ...')
        results['floor'], results['live'] = interleaved(out_dir, plan, log)
        for run in results['live']:
            floor = None if 'error' in run else matching_floor(run, results['floor'])
            if floor is not None:
                run['vs_floor'] = floor_ratios(run, floor)
    results['environment']['loadavg_end'] = os.getloadavg()
    results['environment']['bench_wall_s'] = time.monotonic() - t0
    results['rows'] = table_rows(results)
    results['notes'] = closing_notes(results)
    return results


def write_json(path, results):
    """Write ``results`` as JSON (NaN as null)."""

    def clean(value):
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {str(k): clean(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v) for v in value]
        if isinstance(value, np.generic):
            return clean(value.item())
        return value

    with open(path, 'w', encoding='utf-8') as handle:
        json.dump(clean(results), handle, indent=2)


def main(args):
    """Entry point of ``airgait bench``."""
    from airgait_bringup.demo import results_folder
    from airgait_bringup.graph import install_sigterm_as_interrupt

    install_sigterm_as_interrupt()
    plan = BenchPlan.quick() if args.quick else BenchPlan()
    out_dir = results_folder(args.results, 'bench')
    print(
        f'airgait bench{" --quick" if args.quick else ""}: results in {out_dir}; '
        f'{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start'
    )
    try:
        results = run_bench(plan, out_dir, live=not args.no_live)
    except KeyboardInterrupt:
        print('\nairgait bench: interrupted; every node was stopped')
        return 130
    except (RuntimeError, FileNotFoundError) as exc:
        print(f'airgait bench: failed: {exc}')
        return 1
    results['results'] = out_dir
    write_json(os.path.join(out_dir, 'bench.json'), results)
    print()
    print(format_table(results['rows'], results['budgets']))
    env = results['environment']
    print(
        f'\nmachine: {env.get("cpu", env["machine"])}, {env["cpu_count"]} cores; load '
        f'average {env["loadavg_start"][0]:.2f} -> {env["loadavg_end"][0]:.2f} '
        '(other agents may share this machine: live figures depend on it)'
    )
    for note in results['notes']:
        print(f'note: {note}')
    print(f'bench took {env["bench_wall_s"]:.0f} s; wrote {os.path.join(out_dir, "bench.json")}')
    failed = [row for row in results['rows'] if row['verdict'] == 'FAIL']
    return 1 if failed else 0
