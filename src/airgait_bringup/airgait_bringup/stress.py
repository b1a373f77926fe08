"""`airgait stress` and `airgait stress --soak`: the live walk under load, and a long walk.

``airgait stress`` walks the live graph (gait_reference, couple_controller at 200 Hz,
sim_plant, each in its own process with the shipped YAML) for ``--minutes`` (default 10)
while one busy-loop process per CPU keeps every core saturated at normal priority (what
other work on the control PC does).  It prints the stale-input events and bridged gaps
the controller reported (``controller_state.status``), the plant's watchdog trips and
e-stops (``/diagnostics``), and the peak and RMS tracking error of the steady walk.

``airgait stress --soak`` walks ``--minutes`` (default 30) without the load and records
``controller_state`` to an MCAP rosbag2 with the recorder ``airgait experiment --live
--record`` uses; it prints every node's resident memory slope (MB per 10 min, by least
squares after the first minute), the controller_state samples missing from the bag (by
their step numbers), and each node's CPU share per minute (first, last, lowest, highest).

This process records the walk (controller_state for the figures, the bag) at SCHED_FIFO
below the nodes and above the load, as a recorder on a control PC should run.  Both are
commands of their own, not part of ``make test``; the figures are the machine's as loaded
at the time (say so when quoting them).
"""

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np

# s: how often each node's RSS and CPU time are read from /proc.
SAMPLE_PERIOD_S = 5.0
# s: left out of the RSS slope (imports, first allocations, caches filling).
WARMUP_S = 60.0
# s: window of the CPU share.
CPU_WINDOW_S = 60.0
# SCHED_FIFO priority of this process, which records the walk: below the nodes' (20-30 in
# their YAML), above the load, so the recording keeps up with the graph it records.
RECORDER_PRIORITY = 15
_TICK_S = 1.0 / os.sysconf('SC_CLK_TCK')


# -- figures (no ROS) -------------------------------------------------------------------


def rss_slope_mb_per_10min(times_s, rss_mb, warmup_s=WARMUP_S):
    """Least-squares slope of resident memory (MB per 10 min) after ``warmup_s``.

    ``None`` with fewer than three samples after the warm-up.
    """
    t = np.asarray(times_s, dtype=float)
    m = np.asarray(rss_mb, dtype=float)
    keep = t >= t[0] + warmup_s if t.size else t.astype(bool)
    if keep.sum() < 3:
        return None
    slope = np.polyfit(t[keep], m[keep], 1)[0]
    return float(slope * 600.0)


def cpu_shares(times_s, cpu_s, window_s=CPU_WINDOW_S):
    """CPU share (% of one core) in consecutive windows of ``window_s``."""
    t = np.asarray(times_s, dtype=float)
    c = np.asarray(cpu_s, dtype=float)
    shares = []
    start = 0
    for i in range(1, t.size):
        if t[i] - t[start] >= window_s or i == t.size - 1:
            if t[i] > t[start]:
                shares.append(100.0 * (c[i] - c[start]) / (t[i] - t[start]))
            start = i
    return shares


def missing_steps(steps):
    """Samples missing from a recording, from the publisher's step numbers."""
    unique = sorted(set(int(s) for s in steps))
    if not unique:
        return 0
    return (unique[-1] - unique[0] + 1) - len(unique)


def status_events(statuses):
    """Counts of what the controller reported, from its successive status strings.

    A stale event is a step into ``... stale`` (an input older than its bridge allows);
    a bridged gap is a step into ``ok (...)`` (carried or predicted through a gap).
    """
    stale = bridged = 0
    previous = ''
    for status in statuses:
        kind = (
            'stale'
            if 'stale' in status
            else 'bridged'
            if status.startswith('ok (')
            else 'ok'
            if status == 'ok'
            else 'other'
        )
        if kind != previous:
            stale += kind == 'stale'
            bridged += kind == 'bridged'
        previous = kind
    return {'stale_events': stale, 'bridged_gaps': bridged}


def tracking(data, period_s, ramp_s, settle_cycles=1):
    """Peak and RMS tracking error (deg) per joint over the steady walk of a recording."""
    t = data[:, 0] - data[0, 0]
    keep = t >= ramp_s + settle_cycles * period_s
    err = np.degrees(np.abs(data[keep][:, 1:3] - data[keep][:, 3:5]))
    return {
        joint: {
            'peak_deg': float(err[:, j].max()),
            'rms_deg': float(math.sqrt(float(np.mean(err[:, j] ** 2)))),
        }
        for j, joint in enumerate(('hip', 'knee'))
    }


# -- what runs beside the graph -----------------------------------------------------------


def _normal_scheduling():
    """Run in the child before exec: normal scheduling, not this process's SCHED_FIFO."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def start_load(n=None):
    """One busy-loop process per CPU (or ``n``), at normal priority; their Popen objects."""
    n = n or os.cpu_count() or 1
    return [
        subprocess.Popen(
            [sys.executable, '-c', 'while True: pass'],
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_normal_scheduling,
        )
        for _ in range(n)
    ]


def stop_load(procs):
    """Stop the busy loops."""
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait()


def _proc_sample(pid):
    """``(RSS MB, CPU s)`` of a process from /proc, or None once it is gone."""
    try:
        with open(f'/proc/{pid}/status', encoding='ascii') as handle:
            rss_kb = next(int(line.split()[1]) for line in handle if line.startswith('VmRSS:'))
        with open(f'/proc/{pid}/stat', encoding='ascii') as handle:
            fields = handle.read().rsplit(')', 1)[1].split()
        # After the command name: state is field 3; utime and stime are fields 14, 15.
        cpu_s = (int(fields[11]) + int(fields[12])) * _TICK_S
    except (OSError, StopIteration, IndexError, ValueError):
        return None
    return rss_kb / 1024.0, cpu_s


class ProcessSampler:
    """Samples RSS and CPU time of the graph's node processes every ``period_s``."""

    def __init__(self, procs, period_s=SAMPLE_PERIOD_S):
        self.procs = dict(procs)
        self.period_s = period_s
        self.samples = {name: [] for name in self.procs}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        """Start sampling in a thread; return self."""
        self._thread.start()
        return self

    def _run(self):
        while not self._stop.is_set():
            now = time.monotonic()
            for name, proc in self.procs.items():
                sample = _proc_sample(proc.pid)
                if sample is not None:
                    self.samples[name].append((now, *sample))
            self._stop.wait(self.period_s)

    def stop(self):
        """Stop sampling."""
        self._stop.set()
        self._thread.join(timeout=5.0)

    def figures(self):
        """Per node: RSS first/last (MB), slope (MB/10 min), CPU shares per window (%)."""
        out = {}
        for name, rows in self.samples.items():
            if not rows:
                continue
            t, rss, cpu = (np.asarray(col) for col in zip(*rows, strict=True))
            shares = cpu_shares(t, cpu)
            out[name] = {
                'rss_first_mb': float(rss[0]),
                'rss_last_mb': float(rss[-1]),
                'rss_slope_mb_per_10min': rss_slope_mb_per_10min(t, rss),
                'cpu_pct': [float(s) for s in shares],
            }
        return out


def _monitor(context):
    """A node that keeps every controller_state status and sim_plant's diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from airgait_common.node_helpers import STATE_QOS
    from airgait_msgs.msg import CoupleControllerState

    class LoopMonitor(Node):
        def __init__(self):
            super().__init__('airgait_stress_monitor', context=context)
            self.statuses = []
            self.plant = {}
            self.estops = []
            self.create_subscription(
                CoupleControllerState,
                'controller_state',
                lambda m: self.statuses.append(m.status),
                STATE_QOS,
            )
            self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)

        def _on_diag(self, msg):
            for status in msg.status:
                if status.name.endswith('sim_plant: simulated leg'):
                    self.plant = {kv.key: kv.value for kv in status.values}
                    reason = self.plant.get('estop_reason', '')
                    if reason and reason not in self.estops:
                        self.estops.append(reason)

    return LoopMonitor()


# -- the runs -----------------------------------------------------------------------------


def run(out_dir, minutes, soak=False, period_s=2.0, log=print):
    """Walk for ``minutes`` (loaded unless ``soak``); the figures."""
    from airgait_bringup.demo import run_live
    from airgait_common.realtime import RealtimeSettings, apply_realtime

    log(f'recorder scheduling: {apply_realtime(RealtimeSettings(RECORDER_PRIORITY))}')

    nodes = {}
    monitors = []
    bag_path = os.path.join(out_dir, 'bag') if soak else None

    def make_monitor(context):
        monitors.append(_monitor(context))
        return monitors[-1]

    extra = [make_monitor]
    if soak:
        from airgait_bringup.bag import BagRecorder

        extra.append(
            lambda context: BagRecorder(bag_path, topics=['/controller_state'], context=context)
        )
    load = []

    def on_walk(graph):
        nodes['sampler'] = ProcessSampler(graph.procs).start()
        if not soak:
            load.extend(start_load())
            log(f'load: {len(load)} busy-loop processes (one per CPU)')
        nodes['t0'] = time.monotonic()

    last_note = [0.0]

    def progress(line):
        # run_live notes every 2 s; every 30 s is enough here.
        if line.startswith('  ') and time.monotonic() - last_note[0] < 30.0:
            return
        last_note[0] = time.monotonic()
        log(line)

    cycles = max(1, int(math.ceil(minutes * 60.0 / period_s)))
    try:
        data, period, ramp = run_live(
            out_dir,
            cycles=cycles,
            period_s=period_s,
            extra_nodes=extra,
            on_walk=on_walk,
            log=progress,
        )
    finally:
        stop_load(load)
        if 'sampler' in nodes:
            nodes['sampler'].stop()
    from airgait_bringup.recorder import COLUMNS

    np.savetxt(
        os.path.join(out_dir, 'trace.csv'),
        data,
        delimiter=',',
        header=','.join(COLUMNS),
        comments='',
    )
    monitor = monitors[0]
    plant = monitor.plant
    result = {
        'mode': 'soak' if soak else 'stress',
        'minutes': minutes,
        'period_s': period,
        'walk_s': time.monotonic() - nodes.get('t0', time.monotonic()),
        'load_processes': len(load),
        'load_average': os.getloadavg()[0],
        'tracking': tracking(data, period, ramp),
        'control_steps': int(data.shape[0]),
        **status_events(monitor.statuses),
        'watchdog_trips': int(plant.get('watchdog_trips', 0) or 0),
        'estops': monitor.estops,
        'commands_dropped': int(plant.get('commands_dropped', 0) or 0),
        'commands_stale': int(plant.get('commands_stale', 0) or 0),
        'nodes': nodes['sampler'].figures() if 'sampler' in nodes else {},
    }
    if soak:
        from airgait_bringup.bag import read_topics

        states = read_topics(bag_path, ['/controller_state']).get('/controller_state', [])
        result['bag'] = {
            'path': bag_path,
            'controller_state': len(states),
            'missing': missing_steps(msg.step for _, msg in states),
        }
    return result


def format_result(r):
    """The figures as printable lines."""
    lines = [
        f'{r["mode"]}: live graph (200 Hz), {r["walk_s"] / 60:.1f} min walk at the '
        f'{r["period_s"]:g} s cycle, {r["load_processes"]} load processes; load '
        f'average {r["load_average"]:.2f} at the end (this machine as loaded now)',
        f'  stale events {r["stale_events"]}, bridged gaps {r["bridged_gaps"]}, plant '
        f'watchdog trips {r["watchdog_trips"]}, late commands refused '
        f'{r.get("commands_stale", 0)}, e-stops {len(r["estops"])}'
        + (f' ({"; ".join(r["estops"])})' if r['estops'] else ''),
    ]
    for joint, m in r['tracking'].items():
        lines.append(
            f'  {joint:5s} peak error {m["peak_deg"]:6.2f} deg   RMS {m["rms_deg"]:5.2f} deg'
        )
    if 'bag' in r:
        lines.append(
            f'  controller_state in the bag: {r["bag"]["controller_state"]}, missing '
            f'by step number: {r["bag"]["missing"]}'
        )
    lines.append(
        '  node               RSS MB first  last  slope MB/10 min | CPU % per minute: '
        'first  last   min   max'
    )
    for name, n in r['nodes'].items():
        slope = n['rss_slope_mb_per_10min']
        cpu = n['cpu_pct'] or [float('nan')]
        lines.append(
            f'  {name:17s} {n["rss_first_mb"]:10.1f} {n["rss_last_mb"]:5.1f} '
            f'{"    -" if slope is None else f"{slope:+8.2f}":>15s} | '
            f'{cpu[0]:23.1f} {cpu[-1]:5.1f} {min(cpu):5.1f} {max(cpu):5.1f}'
        )
    return '\n'.join(lines)


def add_arguments(parser):
    """The options of `airgait stress`."""
    parser.add_argument(
        '--minutes', type=float, default=None, help='walk length (default 10, with --soak 30)'
    )
    parser.add_argument(
        '--soak',
        action='store_true',
        help='no load; record controller_state; memory and CPU over time',
    )
    parser.add_argument('--period', type=float, default=2.0, help='gait cycle, s')
    parser.add_argument('--results', default='results', help='folder for the results')


def main(args):
    """Entry point of ``airgait stress``."""
    from airgait_bringup.graph import install_sigterm_as_interrupt
    from airgait_bringup.results import results_folder

    install_sigterm_as_interrupt()
    minutes = args.minutes if args.minutes is not None else (30.0 if args.soak else 10.0)
    out = results_folder(args.results, 'soak' if args.soak else 'stress')
    print(f'airgait stress: results in {out}')
    result = run(out, minutes, soak=args.soak, period_s=args.period)
    print(format_result(result))
    with open(os.path.join(out, 'stress.json'), 'w', encoding='utf-8') as handle:
        json.dump(result, handle, indent=2)
    return 0
