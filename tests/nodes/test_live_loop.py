"""The live ROS graph (separate processes) walks the simulated leg like the offline harness."""

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
from conftest import CONFIG_DIR

from airgait_bringup.demo import run_live, summarize
from airgait_sim.harness import build, run_closed_loop


def test_live_graph_tracks_and_agrees_with_harness(tmp_path):
    data, period, ramp = run_live(str(tmp_path), cycles=2, log=lambda *_: None)
    live = summarize(data, period, ramp)
    law, plant, params = build(CONFIG_DIR, seed=11)
    trace = run_closed_loop(law, plant, ramp + 4 * period, period_s=period, ramp_time_s=ramp,
                            control_rate_hz=params['rate_hz'])
    offline = trace.metrics()
    # Same trajectory within noise: align the two runs on their (identical) reference
    # curves, then compare what the potentiometers measured, sample by sample.
    t_live = data[:, 0] - data[0, 0]
    ref_live, meas_live = data[:, 1:3], data[:, 3:5]
    t_off = trace.t
    offsets = np.arange(0.0, 6.0, 0.001)
    mismatch = [np.mean((np.interp(t_live + o, t_off, trace.column('ref_hip_rad'))
                         - ref_live[:, 0]) ** 2) for o in offsets]
    offset = offsets[int(np.argmin(mismatch))]
    assert math.sqrt(min(mismatch)) < math.radians(0.5), math.sqrt(min(mismatch))
    steady = t_live + offset > ramp + period
    for j, name in enumerate(('meas_hip_rad', 'meas_knee_rad')):
        other = np.interp(t_live[steady] + offset, t_off, trace.column(name))
        rms = math.degrees(math.sqrt(np.mean((other - meas_live[steady, j]) ** 2)))
        print(f'{name}: live vs harness RMS {rms:.2f} deg, offset {offset:.3f} s')
        assert rms < 2.0, (name, rms)
    for joint in ('hip', 'knee'):
        assert live[joint]['rmse_deg'] < 4.0, live
        assert abs(live[joint]['time_shift_ms']) < 40.0, live
        # Same plant class and controller: the live graph (real time, DDS, timer jitter)
        # stays within a couple of degrees and tens of ms of the lockstep run.
        assert abs(live[joint]['rmse_deg'] - offline[joint]['rmse_deg']) < 2.0, (live, offline)
        assert abs(live[joint]['time_shift_ms'] - offline[joint]['time_shift_ms']) < 25.0, \
            (live, offline)
    # The controller ran at its rate (200 Hz; a loaded 2-core machine drops some ticks).
    assert live['control_steps'] > 0.7 * params['rate_hz'] * 2 * period, live
    logs = tmp_path / 'logs'
    for name in ('gait_reference', 'couple_controller', 'sim_plant'):
        assert 'Traceback' not in (logs / f'{name}.log').read_text()


def test_demo_command_writes_results_and_ctrl_c_leaves_no_orphans(tmp_path):
    """`airgait demo` interrupted mid-walk: exit 130, no traceback, no node left running."""
    proc = subprocess.Popen([sys.executable, '-m', 'airgait_bringup.cli', 'demo', '--results',
                             str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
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
    nodes = [line for line in ps.splitlines()
             if any(f'lib/{pkg}/' in line for pkg in ('airgait_control', 'airgait_sim'))
             and 'pytest' not in line]
    assert not nodes, nodes
    assert leftovers.returncode != 0 or not leftovers.stdout.strip()
    folders = list(tmp_path.iterdir())
    assert len(folders) == 1
    for name in ('gait_reference', 'couple_controller', 'sim_plant'):
        log = (folders[0] / 'logs' / f'{name}.log').read_text()
        assert 'Traceback' not in log, log


def test_demo_metrics_json(tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'airgait_bringup.cli', 'demo', '--results',
                           str(tmp_path), '--cycles', '1'], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    folder = next(tmp_path.iterdir())
    metrics = json.loads((folder / 'metrics.json').read_text())
    assert metrics['hip']['rmse_deg'] < 4.0 and metrics['knee']['rmse_deg'] < 4.0
    assert (folder / 'excursion.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'RMSE' in proc.stdout and 'time shift' in proc.stdout
