"""The live ROS graph (separate processes) walks the simulated leg like the offline harness."""

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import CONFIG_DIR

from airgait_bringup.demo import cycle_rmse_deg, run_live, summarize
from airgait_control.model.metrics import tracking_metrics
from airgait_sim.harness import run_closed_loop

pytestmark = [pytest.mark.live, pytest.mark.timeout(300)]


def test_live_graph_tracks_and_agrees_with_harness(tmp_path):
    # One run, no retry: the nodes run SCHED_FIFO, the controller bridges input gaps and
    # the plant holds then ramps on command loss, so a VM stall no longer vents the leg.
    # Mode mpc: at the 2 s cycle the couple law latches the hip soft limit in about two live
    # runs of five under the bridge's rules (README, harness against live graph), mpc in
    # none; the comparison is of the loops, so it takes the controller that walks in both.
    from airgait_bringup.experiment import make_law

    out = tmp_path / 'run'
    # Three evaluated cycles: the median of three ignores the one cycle a VM stall spoils
    # (a median of two is their mean, and one stalled cycle carried it past 4 deg).
    data, period, ramp = run_live(
        str(out), log=lambda *_: None, cycles=3, overrides={'couple_controller': {'mode': 'mpc'}}
    )
    live = summarize(data, period, ramp)

    def harness(engage_after_s=0.0):
        law, plant, params = make_law(CONFIG_DIR, 'mpc', seed=11)
        # Long enough to cover the live recording whatever the start-up delay of its graph.
        trace = run_closed_loop(
            law,
            plant,
            ramp + 8 * period,
            period_s=period,
            ramp_time_s=ramp,
            control_rate_hz=params['rate_hz'],
            engage_after_s=engage_after_s,
        )
        return trace, params

    trace, params = harness()
    # Same trajectory within noise: align the two runs on their (identical) reference
    # curves, then compare what the potentiometers measured, sample by sample.  The live
    # reference is a function of its node's clock, which a scheduling stall can hold back
    # by tens of ms, so the alignment is redone on each 1 s window.
    t_live = data[:, 0] - data[0, 0]
    ref_live, meas_live = data[:, 1:3], data[:, 3:5]
    ref_off = trace.column('ref_hip_rad')

    def best_offset(sel, candidates):
        errors = [
            np.mean((np.interp(t_live[sel] + o, trace.t, ref_off) - ref_live[sel, 0]) ** 2)
            for o in candidates
        ]
        # After the ramp the reference repeats every period, so whole periods apart fit
        # alike (to rounding); the earliest is the live clock's, which starts at zero.
        errors = np.asarray(errors)
        i = int(np.flatnonzero(errors <= errors.min() + 1e-12)[0])
        return candidates[i], math.sqrt(errors[i])

    window = 1.0
    offset, _ = best_offset(t_live < window, np.arange(0.0, 5.0 * period, 0.001))
    # The live controller engaged when its recording starts, `offset` into the reference's
    # ramp: the harness engages there too, so both walks start alike.
    trace, params = harness(engage_after_s=offset)
    # Over the harness's share of the live evaluated walk (after the ramp and a settling
    # cycle of the live recording).
    keep = trace.t >= offset + ramp + period
    offline = tracking_metrics(
        trace.t[keep], trace.data[keep][:, 1:3], trace.data[keep][:, 3:5], period_s=period
    )
    squares = {0: [], 1: []}
    window_rms = {0: [], 1: []}
    for start in np.arange(0.0, t_live[-1] - window, window):
        sel = (t_live >= start) & (t_live < start + window)
        offset, ref_rms = best_offset(sel, offset + np.arange(-0.15, 0.15, 0.001))
        if start + offset < ramp + period:
            continue  # compare the steady walk only (the start-up holds processes back)
        # The references coincide up to the age of the latest GaitReference at each
        # control tick (0-5 ms at 200 Hz, up to ~1 deg at the fastest hip motion).
        assert ref_rms < math.radians(1.5), (start, ref_rms)
        for j, name in enumerate(('meas_hip_rad', 'meas_knee_rad')):
            other = np.interp(t_live[sel] + offset, trace.t, trace.column(name))
            squares[j].extend((other - meas_live[sel, j]) ** 2)
            window_rms[j].append(
                math.degrees(math.sqrt(np.mean((other - meas_live[sel, j]) ** 2)))
            )
    for j, name in enumerate(('hip', 'knee')):
        rms = math.degrees(math.sqrt(np.mean(squares[j])))
        median = float(np.median(window_rms[j]))
        print(
            f'{name}: live vs harness RMS {rms:.2f} deg over {len(squares[j])} samples, '
            f'median 1 s window {median:.2f} deg'
        )
        # Median window measured here: 0.3-1.0 deg; a wrong plant, geometry or law
        # differs by tens of degrees.  The median, not the whole walk: a stall of the
        # loaded machine spoils the window it falls in, and the first window still holds
        # the two loops' different start transients (4-5 deg there, quiet machine).
        assert len(squares[j]) > 300 and median < 4.0, (name, rms, window_rms[j])
    offline_cycles = cycle_rmse_deg(
        trace.t[keep], trace.data[keep][:, 1:3], trace.data[keep][:, 3:5], period
    )
    for joint in ('hip', 'knee'):
        # Median cycles (a stall spoils the cycle it falls in), time shifts of the walk.
        live_rmse = float(np.median(live['cycle_rmse_deg'][joint]))
        offline_rmse = float(np.nanmedian(offline_cycles[joint]))
        assert live_rmse < 4.0, live
        assert abs(live[joint]['time_shift_ms']) < 40.0, live
        # Same plant class and controller: the live graph (real time, DDS, timer jitter)
        # stays within a couple of degrees and tens of ms of the lockstep run.
        assert abs(live_rmse - offline_rmse) < 2.0, (live, offline_cycles)
        assert abs(live[joint]['time_shift_ms'] - offline[joint]['time_shift_ms']) < 25.0, (
            live,
            offline,
        )
    # The controller ran at its rate (200 Hz; a loaded 2-core machine drops some ticks).
    assert live['control_steps'] > 0.7 * params['rate_hz'] * 2 * period, live
    logs = out / 'logs'
    for name in ('gait_reference', 'couple_controller', 'sim_plant'):
        assert 'Traceback' not in (logs / f'{name}.log').read_text()


def test_demo_command_writes_results_and_ctrl_c_leaves_no_orphans(tmp_path):
    """`airgait demo` interrupted mid-walk: exit 130, no traceback, no node left running."""
    proc = subprocess.Popen(
        [sys.executable, '-m', 'airgait_bringup.cli', 'demo', '--results', str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        out = ''
        while 'walking' not in out and time.monotonic() < deadline:
            out += proc.stdout.readline()
        assert 'walking' in out, out
        time.sleep(1.0)
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in the terminal sends
        rest, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    out += rest
    assert proc.returncode == 130, out
    assert 'Traceback' not in out
    time.sleep(0.5)
    leftovers = subprocess.run(['pgrep', '-f', str(tmp_path)], capture_output=True, text=True)
    ps = subprocess.run(['ps', '-eo', 'pid,args'], capture_output=True, text=True).stdout
    nodes = [
        line
        for line in ps.splitlines()
        if any(f'lib/{pkg}/' in line for pkg in ('airgait_control', 'airgait_sim'))
        and 'pytest' not in line
    ]
    assert not nodes, nodes
    assert leftovers.returncode != 0 or not leftovers.stdout.strip()
    folders = list(tmp_path.iterdir())
    assert len(folders) == 1
    for name in ('gait_reference', 'couple_controller', 'sim_plant'):
        log = (folders[0] / 'logs' / f'{name}.log').read_text()
        assert 'Traceback' not in log, log


def test_demo_metrics_json(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            '-m',
            'airgait_bringup.cli',
            'demo',
            '--results',
            str(tmp_path),
            '--cycles',
            '3',
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    folder = next(tmp_path.iterdir())
    metrics = json.loads((folder / 'metrics.json').read_text())
    cycles = metrics['cycle_rmse_deg']
    assert len(cycles['hip']) == len(cycles['knee']) == 3, cycles
    # The whole-trial RMSE is the root of the mean square of the three equal cycles.
    for joint in ('hip', 'knee'):
        whole = math.sqrt(np.mean(np.square(cycles[joint])))
        assert abs(whole - metrics[joint]['rmse_deg']) < 0.05 * whole, (joint, metrics)
    # The median cycle: a VM stall spoils the cycle it falls in (the couple law, harness:
    # 1.0 / 1.2 deg).
    assert np.median(cycles['hip']) < 4.0 and np.median(cycles['knee']) < 4.0, cycles
    assert (folder / 'excursion.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'RMSE' in proc.stdout and 'time shift' in proc.stdout


def test_live_plan_mode_plays_the_1s_plan(tmp_path):
    overrides = {'couple_controller': {'mode': 'plan'}, 'gait_reference': {'period_s': 1.0}}
    data, period, ramp = run_live(
        str(tmp_path), cycles=6, overrides=overrides, log=lambda *_: None
    )
    log = (tmp_path / 'logs' / 'couple_controller.log').read_text()
    assert 'plans: 1 s' in log and 'playing the 1 s plan' in log, log
    # Per-cycle RMSE, and its median over the evaluated cycles: a loaded 2-core machine stalls the
    # graph for 50-250 ms a few times a minute (stale inputs: the controller stops
    # commanding, the plant vents), which spoils the cycle it falls in for any controller, and
    # at the 1 s cycle the one after it too (a 253 ms gait_reference stall under load:
    # 7.0 / 21.9 and 5.8 / 18.1 deg, then 0.9 / 1.7 deg).  Six cycles keep the median on the
    # walk's own.
    cycles = summarize(data, period, ramp)['cycle_rmse_deg']
    per_cycle = [
        c for c in zip(cycles['hip'], cycles['knee'], strict=True) if np.all(np.isfinite(c))
    ]
    assert len(per_cycle) >= 5, per_cycle
    median = np.median(np.array(per_cycle), axis=0)
    # Harness: 0.9 / 1.8 deg; live, loaded: 0.8-0.9 / 1.4-1.6 deg.  The couple law on the live
    # graph: 14-16 / 28 deg (e-stop), the plan without its feedback drifts past 6 deg at the
    # hip: both fail here.
    assert median[0] < 3.0 and median[1] < 5.0, (median, per_cycle, log)
