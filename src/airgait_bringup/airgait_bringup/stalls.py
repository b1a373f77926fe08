"""`airgait stalls`: what holds a 200 Hz loop back on this machine, measured.

Each probe is a child process that runs a loop at ``rate_hz`` for ``seconds`` and records,
for every tick, how late it ran (against its ideal grid), next to what the kernel and the
interpreter did meanwhile:

``plain``
    a Python loop paced by ``time.sleep`` (no ROS): scheduling and the VM alone;
``ros``
    an rclpy node on the EventsExecutor with a steady timer that publishes a
    ``MusclePressures`` and receives it back over DDS (loopback): the executor and DDS,
    and the send-to-receive latency;
``ros-tuned``
    the same with what the nodes do at start (:mod:`airgait_common.realtime`):
    the start-up heap frozen out of the collector, and SCHED_FIFO where allowed.

``airgait stalls --harness`` silences the controller on the offline harness instead
(:mod:`airgait_bringup.stall_sweep`).

``airgait stalls --inject NODE`` runs the live graph (2 s cycle) instead and holds one
node back on purpose with SIGSTOP/SIGCONT for each of ``--durations`` (ms), 2 s apart
after the ramp and a settling cycle; for each stall it reports how long the controller
sent nothing, how far the plant's command-loss ramp got (the plant holds for its
``watchdog_timeout_s``, then ramps at ``command_loss_ramp_pa_per_s``), how long after
SIGCONT the controller commanded again, when the tracking error was back within its peak
away from the stalls, and the largest tracking error until then.

Every probe also reports the longest garbage-collection pause (``gc.callbacks``), the
CPU time the hypervisor took from this VM (``steal`` in ``/proc/stat``) and the
involuntary context switches of the process.  The figures are the machine's as it is
loaded now: say so when quoting them.
"""

import argparse
import gc
import json
import math
import os
import subprocess
import sys
import time

from airgait_bringup.stall_sweep import add_arguments, positive_numbers

PROBES = ('plain', 'ros', 'ros-tuned')


def _steal_ticks():
    with open('/proc/stat', encoding='ascii') as handle:
        fields = handle.readline().split()
    # cpu user nice system idle iowait irq softirq steal ...
    return int(fields[8]) if len(fields) > 8 else 0, sum(int(f) for f in fields[1:])


class _GcTimer:
    """Durations (s) of every collection, per generation, from ``gc.callbacks``."""

    def __init__(self):
        self.pauses = []
        self._t0 = None
        gc.callbacks.append(self._on_gc)

    def _on_gc(self, phase, info):
        if phase == 'start':
            self._t0 = time.perf_counter()
        elif self._t0 is not None:
            self.pauses.append((info['generation'], time.perf_counter() - self._t0))
            self._t0 = None


def _summary(lateness_s, gc_timer, steal0, extra=None):
    import numpy as np

    late = np.asarray(lateness_s) * 1e3
    steal1 = _steal_ticks()
    total = max(steal1[1] - steal0[1], 1)
    pauses = [p for _, p in gc_timer.pauses]
    usage = _rusage()
    out = {
        'ticks': int(late.size),
        'late_p50_ms': float(np.percentile(late, 50)) if late.size else None,
        'late_p99_ms': float(np.percentile(late, 99)) if late.size else None,
        'late_max_ms': float(late.max()) if late.size else None,
        'late_over_10ms': int((late > 10.0).sum()),
        'late_over_50ms': int((late > 50.0).sum()),
        'gc_collections': len(pauses),
        'gc_max_ms': 1e3 * max(pauses) if pauses else 0.0,
        'gc_gen2': sum(1 for g, _ in gc_timer.pauses if g == 2),
        'steal_pct': 100.0 * (steal1[0] - steal0[0]) / total,
        'involuntary_switches': usage,
    }
    out.update(extra or {})
    return out


def _rusage():
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_nivcsw


def probe_plain(rate_hz, seconds):
    """Sleep-paced loop without ROS; lateness of every tick (s)."""
    timer = _GcTimer()
    steal0 = _steal_ticks()
    period = 1.0 / rate_hz
    late = []
    t0 = time.monotonic()
    due = t0 + period
    while due < t0 + seconds:
        time.sleep(max(0.0, due - time.monotonic()))
        late.append(time.monotonic() - due)
        # What a control step allocates: a few small objects per tick.
        _ = [float(i) for i in range(12)]
        due += period
    return _summary(late, timer, steal0)


def probe_ros(rate_hz, seconds, tuned):
    """A steady timer publishing MusclePressures to itself over DDS."""
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.experimental import EventsExecutor

    from airgait_common.node_helpers import COMMAND_QOS
    from airgait_msgs.msg import MusclePressures

    rclpy.init()
    node = rclpy.create_node('stall_probe')
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    latency = []
    late = []
    pub = node.create_publisher(MusclePressures, 'stall_probe', COMMAND_QOS)

    def on_msg(msg):
        sent = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        latency.append(time.monotonic() - sent)

    node.create_subscription(MusclePressures, 'stall_probe', on_msg, COMMAND_QOS)
    period = 1.0 / rate_hz
    state = {'due': None}
    msg = MusclePressures()

    def on_timer():
        now = time.monotonic()
        if state['due'] is None:
            state['due'] = now
        else:
            state['due'] += period
            late.append(now - state['due'])
            if now - state['due'] > period:
                state['due'] = now  # a timer skips missed periods, so does the grid
        sec = int(now)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, int((now - sec) * 1e9)
        msg.pressure_pa = [1.0e5] * 6
        pub.publish(msg)

    node.create_timer(period, on_timer, clock=steady)
    note = 'default'
    if tuned:
        from airgait_common.realtime import RealtimeSettings, apply_realtime

        note = apply_realtime(RealtimeSettings(priority=10, cpus=()))
    executor = EventsExecutor()
    executor.add_node(node)
    # Discovery of its own subscription first, so latency starts with a matched pair.
    end = time.monotonic() + 2.0
    while time.monotonic() < end and pub.get_subscription_count() == 0:
        executor.spin_once(timeout_sec=0.05)
    late.clear()
    timer = _GcTimer()
    steal0 = _steal_ticks()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    import numpy as np

    lat = np.asarray(latency) * 1e3
    extra = {
        'dds_latency_p99_ms': float(np.percentile(lat, 99)) if lat.size else None,
        'dds_latency_max_ms': float(lat.max()) if lat.size else None,
        'realtime': note,
    }
    out = _summary(late, timer, steal0, extra)
    node.destroy_node()
    rclpy.try_shutdown()
    return out


def _child(args):
    if args.child == 'plain':
        result = probe_plain(args.rate, args.seconds)
    else:
        result = probe_ros(args.rate, args.seconds, tuned=args.child == 'ros-tuned')
    print('RESULT ' + json.dumps(result), flush=True)
    return 0


def run(probes, rate_hz, seconds, log=print):
    """Run each probe in its own process, one after the other; their figures."""
    results = {}
    for name in probes:
        argv = [
            sys.executable,
            '-m',
            'airgait_bringup.stalls',
            '--child',
            name,
            '--rate',
            str(rate_hz),
            '--seconds',
            str(seconds),
        ]
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=seconds + 60)
        line = next((ln for ln in proc.stdout.splitlines() if ln.startswith('RESULT ')), None)
        if line is None:
            log(f'{name}: failed (status {proc.returncode})\n{proc.stdout}{proc.stderr}')
            continue
        results[name] = json.loads(line[len('RESULT ') :])
    return results


def table(results, rate_hz, seconds):
    """The figures as a printable table."""
    head = (
        f'stall probes: {rate_hz:g} Hz loops, {seconds:g} s each, this machine as loaded '
        f'now (load average {os.getloadavg()[0]:.2f})\n'
        'probe      ticks  late p50   p99    max  >10ms >50ms | gc n  gen2  max ms | '
        'steal %  invol.sw | DDS p99   max ms\n'
    )
    rows = []
    for name, r in results.items():
        dds = (
            f'{r["dds_latency_p99_ms"]:7.2f} {r["dds_latency_max_ms"]:7.1f}'
            if r.get('dds_latency_p99_ms') is not None
            else '      -       -'
        )
        rows.append(
            f'{name:9s} {r["ticks"]:6d} {r["late_p50_ms"]:8.2f} {r["late_p99_ms"]:6.2f} '
            f'{r["late_max_ms"]:6.1f} {r["late_over_10ms"]:6d} {r["late_over_50ms"]:5d}'
            f' | {r["gc_collections"]:4d} {r["gc_gen2"]:5d} {r["gc_max_ms"]:7.2f} | '
            f'{r["steal_pct"]:7.2f} {r["involuntary_switches"]:9d} | {dds}'
            + (f'   ({r["realtime"]})' if r.get('realtime', 'default') != 'default' else '')
        )
    return head + '\n'.join(rows)


INJECT_NODES = ('couple_controller', 'gait_reference', 'sim_plant')
STALL_SPACING_S = 2.0
WATCHDOG_S = 0.05
LOSS_RAMP_PA_PER_S = 2.0e6


def _stall_thread(graph, name, durations_s, first_s, events):
    """SIGSTOP/SIGCONT ``name`` for each duration, ``STALL_SPACING_S`` apart."""
    import signal
    import threading

    proc = graph.procs[name]

    def run():
        time.sleep(first_s)
        for d in durations_s:
            t0 = time.time()
            os.kill(proc.pid, signal.SIGSTOP)
            time.sleep(d)
            os.kill(proc.pid, signal.SIGCONT)
            events.append((d, t0, time.time()))
            time.sleep(STALL_SPACING_S)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def inject(name, durations_ms, out_dir, log=print):
    """Stall ``name`` on the live graph for each duration; the figures per stall."""
    import numpy as np

    from airgait_bringup.demo import run_live, summarize

    durations_s = [d / 1000.0 for d in durations_ms]
    events = []
    period = 2.0
    ramp = 2.0
    first_s = ramp + period
    walk_s = first_s + len(durations_s) * STALL_SPACING_S + 1.0
    cycles = max(1, int(math.ceil((walk_s - ramp) / period)) - 1)
    threads = []
    data, period, ramp = run_live(
        out_dir,
        cycles=cycles,
        period_s=period,
        log=lambda *_: None,
        on_walk=lambda graph: threads.append(
            _stall_thread(graph, name, durations_s, first_s, events)
        ),
    )
    for thread in threads:
        thread.join(timeout=10.0)
    t = data[:, 0]
    err = np.degrees(np.abs(data[:, 1:3] - data[:, 3:5]))
    steady = t >= t[0] + ramp + period
    quiet = steady.copy()
    rows = []
    for d, t0, t1 in events:
        quiet &= ~((t >= t0 - 0.1) & (t <= t1 + STALL_SPACING_S - 0.1))
        win = (t >= t0 - 0.05) & (t <= t1 + STALL_SPACING_S - 0.1)
        tw = t[win]
        gaps = np.diff(tw) if tw.size > 1 else np.array([0.0])
        silent_s = float(gaps.max()) if gaps.size else float('nan')
        after = t[t > t1]
        back_ms = float((after[0] - t1) * 1e3) if after.size else float('nan')
        fall_pa = min(6.0e5, max(0.0, silent_s - WATCHDOG_S) * LOSS_RAMP_PA_PER_S)
        rows.append(
            {
                'stall_ms': d * 1e3,
                'controller_silent_ms': silent_s * 1e3,
                'plant_ramp_kpa': fall_pa / 1e3,
                'commanding_after_sigcont_ms': back_ms,
                'peak_error_hip_deg': float(err[win, 0].max()) if win.any() else None,
                'peak_error_knee_deg': float(err[win, 1].max()) if win.any() else None,
            }
        )
    band = err[quiet].max(axis=0) if quiet.any() else err.max(axis=0)
    for (_d, _t0, t1), row in zip(events, rows, strict=True):
        # Back to normal: the last time within the spacing that the error left the band
        # of the walk away from the stalls (its peak, per joint).
        late = (t > t1) & (t <= t1 + STALL_SPACING_S - 0.1) & np.any(err > band, axis=1)
        row['settled_after_sigcont_ms'] = float((t[late][-1] - t1) * 1e3) if late.any() else 0.0
    base = {
        'peak_error_hip_deg': float(err[quiet, 0].max()),
        'peak_error_knee_deg': float(err[quiet, 1].max()),
        'band_deg': [float(b) for b in band],
    }
    whole = summarize(data, period, ramp)
    return {
        'node': name,
        'stalls': rows,
        'unstalled_peak_error': base,
        'rmse_deg': (whole['hip']['rmse_deg'], whole['knee']['rmse_deg']),
    }


def inject_table(results):
    """The injection figures as a printable table."""
    lines = [
        f'stalls injected with SIGSTOP/SIGCONT on the live graph (2 s cycle; load '
        f'average {os.getloadavg()[0]:.2f}: the machine as loaded now)',
        'node               stall | controller silent  plant ramp | after SIGCONT: '
        'commanding  settled | peak error hip  knee (deg)',
    ]
    for r in results:
        for row in r['stalls']:
            lines.append(
                f'{r["node"]:17s} {row["stall_ms"]:4.0f} ms | '
                f'{row["controller_silent_ms"]:11.0f} ms '
                f'{row["plant_ramp_kpa"]:7.0f} kPa '
                f'| {row["commanding_after_sigcont_ms"]:21.1f} ms '
                f'{row["settled_after_sigcont_ms"]:5.0f} ms | '
                f'{row["peak_error_hip_deg"]:12.2f} {row["peak_error_knee_deg"]:5.2f}'
            )
        b = r['unstalled_peak_error']
        lines.append(
            f'{r["node"]:17s}  none |    (away from the stalls: peak error hip '
            f'{b["peak_error_hip_deg"]:.2f}, knee {b["peak_error_knee_deg"]:.2f}; '
            f'walk RMSE {r["rmse_deg"][0]:.2f} / {r["rmse_deg"][1]:.2f} deg)'
        )
    return '\n'.join(lines)


def build_parser(parser=None):
    """The options of `airgait stalls` (on ``parser`` if given)."""
    parser = parser or argparse.ArgumentParser(prog='airgait stalls', description=__doc__)
    parser.add_argument('--seconds', type=float, default=20.0, help='length of each probe')
    parser.add_argument('--rate', type=float, default=200.0, help='loop rate, Hz')
    parser.add_argument(
        '--probe', action='append', choices=PROBES, help='probe to run (repeatable; default: all)'
    )
    parser.add_argument('--json', help='also write the figures to this file')
    parser.add_argument(
        '--inject',
        action='append',
        choices=INJECT_NODES,
        help='stall this node of the live graph on purpose (repeatable)',
    )
    parser.add_argument(
        '--durations',
        type=lambda s: positive_numbers(s, '--durations'),
        default='20,50,100,200',
        help='stall lengths for --inject, ms, comma-separated',
    )
    parser.add_argument('--results', default='results', help='folder for --inject runs')
    parser.add_argument(
        '--harness',
        action='store_true',
        help='silence the controller on purpose on the offline harness instead (a table)',
    )
    add_arguments(parser)
    parser.add_argument('--child', choices=PROBES, help=argparse.SUPPRESS)
    return parser


def main(args):
    """Run the probes and print the table; 0 if every probe ran."""
    if args.child:
        return _child(args)
    if args.harness:
        from airgait_bringup import stall_sweep

        return stall_sweep.main(args)
    if args.inject:
        from airgait_bringup.results import results_folder

        durations = args.durations
        out = results_folder(args.results, 'stalls')
        results = [inject(name, durations, os.path.join(out, name)) for name in args.inject]
        print(inject_table(results))
        with open(args.json or os.path.join(out, 'stalls.json'), 'w', encoding='utf-8') as handle:
            json.dump(results, handle, indent=2)
        return 0
    probes = args.probe or list(PROBES)
    results = run(probes, args.rate, args.seconds)
    print(table(results, args.rate, args.seconds))
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as handle:
            json.dump(results, handle, indent=2)
    return 0 if len(results) == len(probes) else 1


if __name__ == '__main__':
    raise SystemExit(main(build_parser().parse_args()))
