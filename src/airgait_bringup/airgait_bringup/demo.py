"""`airgait demo`: walk the simulated leg on the live ROS graph and report how it tracked.

gait_reference, couple_controller and sim_plant run as separate processes with the
shipped YAML (as ``ros2 launch airgait_bringup sim.launch.py`` would start them); this
process records ``controller_state``, stops the graph cleanly, and writes
``metrics.json``, ``excursion.png`` (like the paper's Fig. 6), ``trace.csv`` and the
nodes' logs into a results folder.
"""

import json
import math
import os
import time

import numpy as np
import rclpy
from rclpy.experimental import EventsExecutor

from airgait_bringup.graph import (
    NodeGraph,
    NodeSpec,
    check_stop,
    install_sigterm_as_interrupt,
)
from airgait_bringup.recorder import COLUMNS, StateRecorder
from airgait_bringup.results import ToolError, results_folder
from airgait_common.config_files import config_dir
from airgait_common.conventions import JOINTS
from airgait_common.param_spec import node_parameters
from airgait_common.realtime import fifo_while
from airgait_control.model.metrics import tracking_metrics

# SCHED_FIFO priority of the recording while the graph runs: above the machine's other
# work, below every node of the graph (realtime_priority in config/*.yaml, 20-30).
RECORDER_PRIORITY = 10

GRAPH = (
    ('airgait_control', 'gait_reference'),
    ('airgait_control', 'couple_controller'),
    ('airgait_sim', 'sim_plant'),
)


class DemoError(ToolError):
    """The live run failed (a node died or never started commanding)."""


def graph_specs(config, overrides=None, plant=GRAPH[2]):
    """NodeSpecs of the sim graph with the shipped YAML and per-node overrides."""
    overrides = overrides or {}
    specs = []
    for package, name in GRAPH[:2] + (plant,):
        specs.append(
            NodeSpec(package, name, [os.path.join(config, f'{name}.yaml')], overrides.get(name))
        )
    return specs


def run_live(
    out_dir,
    cycles=4,
    period_s=None,
    settle_cycles=1,
    overrides=None,
    start_timeout_s=60.0,
    log=print,
    extra_nodes=(),
    extra_specs=(),
    hold=False,
    on_walk=None,
):
    """Run the live graph, record it, stop it; return (recording array, period, ramp).

    ``on_walk``: ``on_walk(graph)`` is called once when the walk starts (e.g. to start a
    thread that stalls a node on purpose); the graph's ``procs`` are the node processes.

    ``extra_nodes``: callables ``make(context) -> Node`` spun with the recorder from
    before the graph starts until after it stopped (e.g. a bag recorder), then destroyed.
    ``extra_specs``: further node processes started with the graph (e.g. the console).
    ``hold``: after the evaluated walk, keep the graph running until Ctrl-C (SIGINT or
    SIGTERM); the returned recording is still the evaluated walk only.

    Raises
    ------
    DemoError
        If a node exits early or the controller never starts commanding.
    """
    config = config_dir()
    gait_params = node_parameters(config, 'gait_reference')
    overrides = {k: dict(v) for k, v in (overrides or {}).items()}
    if period_s is not None:
        overrides.setdefault('gait_reference', {})['period_s'] = float(period_s)
    period = float(overrides.get('gait_reference', {}).get('period_s', gait_params['period_s']))
    ramp = gait_params['ramp_time_s']
    duration = ramp + (settle_cycles + cycles) * period
    graph = NodeGraph(
        graph_specs(config, overrides) + list(extra_specs), os.path.join(out_dir, 'logs')
    )
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    recorder = StateRecorder(context=context)
    # The events executor, in a thread of its own: with the single-threaded executor in
    # this tool's loop a bag recorder fell behind the 1 kHz joint_states and lost samples.
    executor = EventsExecutor(context=context)
    executor.add_node(recorder)
    extras = []
    spinner = _Spinner(executor)
    evaluated = codes = None
    try:
        for make in extra_nodes:
            extras.append(make(context))
            executor.add_node(extras[-1])
        with fifo_while(RECORDER_PRIORITY) as scheduling:
            spinner.start()
            log(f'recording with {scheduling}')
            graph.start()
            log(f'started {", ".join(name for _, name in GRAPH)}; waiting for the controller')
            t_start = time.monotonic()
            while not recorder.rows:
                spinner.wait(0.05)
                _check_alive(graph)
                if time.monotonic() - t_start > start_timeout_s:
                    raise DemoError(
                        f'controller never commanded within {start_timeout_s:g} s '
                        f'(last status: {recorder.last_status!r})'
                    )
            log(f'walking: {ramp:g} s ramp + {settle_cycles + cycles} cycles of {period:g} s')
            t_walk = time.monotonic()
            last_note = 0
            if on_walk is not None:
                on_walk(graph)

            # The walk ends when the recording covers it (by the samples' stamps), not
            # when this process's clock says so: a recorder that fell behind on a loaded
            # machine still has the last seconds queued.
            def covered_s():
                return recorder.rows[-1][0] - recorder.rows[0][0]

            while covered_s() < duration:
                if time.monotonic() - t_walk > duration + start_timeout_s:
                    raise DemoError(
                        f'the recording covers {covered_s():.1f} of {duration:g} '
                        f's after {duration + start_timeout_s:g} s'
                    )
                spinner.wait(0.02)
                _check_alive(graph)
                elapsed = int(time.monotonic() - t_walk)
                if elapsed >= last_note + 2:
                    last_note = elapsed
                    log(f'  {elapsed:3d} s / {duration:.0f} s')
            evaluated = len(recorder.rows)
            if hold:
                log('evaluated walk done; the graph keeps running: Ctrl-C stops it')
                try:
                    while True:
                        spinner.wait(0.05)
                        _check_alive(graph)
                except KeyboardInterrupt:
                    log('stopping the graph')
            codes = graph.stop()
            # What the graph sent before it stopped is still queued for the recorders.
            _drain([recorder, *extras])
    finally:
        if codes is None:
            codes = graph.stop()
        spinner.stop()
        for node in [recorder, *extras]:
            executor.remove_node(node)
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    if evaluated is not None:
        del recorder.rows[evaluated:]
    bad = {name: code for name, code in codes.items() if code not in (0, None)}
    if bad:
        log(f'warning: nodes exited with {bad} on shutdown (see {graph.log_dir})')
    return recorder.array(), period, ramp


def _progress(nodes):
    """How many messages the recording nodes have taken so far."""
    return sum(getattr(n, 'samples', 0) + sum(getattr(n, 'counts', {}).values()) for n in nodes)


def _drain(nodes, quiet_s=0.3, limit_s=5.0):
    """Wait until the recording nodes took what is still queued for them (bounded)."""
    end = time.monotonic() + limit_s
    last, since = _progress(nodes), time.monotonic()
    while time.monotonic() < end and time.monotonic() - since < quiet_s:
        time.sleep(0.02)
        now = _progress(nodes)
        if now != last:
            last, since = now, time.monotonic()


class _Spinner:
    """Spins the recording nodes' executor in a thread, so no message waits for the tool.

    :meth:`wait` is the tool's loop's sleep: it raises what the spin thread raised, and
    a Ctrl-C (SIGINT/SIGTERM, see ``install_sigterm_as_interrupt``) lands in the tool's
    own thread.
    """

    def __init__(self, executor):
        import threading

        self._executor = executor
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='recorder-spin', daemon=True)
        self.error = None

    def _run(self):
        try:
            while not self._stop.is_set():
                self._executor.spin_once(timeout_sec=0.05)
        except Exception as exc:  # noqa: BLE001 - handed to the tool's thread by wait()
            self.error = exc

    def start(self):
        """Start spinning."""
        self._thread.start()

    def wait(self, seconds):
        """Sleep ``seconds`` in the tool's thread; raise what stopped the spin thread."""
        time.sleep(seconds)
        check_stop()
        if self.error is not None:
            raise DemoError(f'the recorder stopped: {self.error}')

    def stop(self):
        """Stop spinning and wait for the thread (bounded)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)


def _check_alive(graph):
    dead = graph.dead()
    if dead:
        name, code = next(iter(dead.items()))
        raise DemoError(f'{name} exited with status {code}:\n{graph.log_tail(name)}')


def cycle_rmse_deg(t, reference, measured, period):
    """RMSE of each whole gait cycle from ``t[0]``, per joint (deg).

    A stall of the machine spoils the cycle it falls in; this says which one.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times, s, increasing.
    reference, measured : ndarray, shape (N, 2)
        Hip and knee angles, rad.
    period : float
        Gait cycle, s.

    Returns
    -------
    dict
        ``{'hip': [...], 'knee': [...]}``: one value per cycle the recording covers to
        within 5 % (NaN for a cycle without samples).
    """
    err = np.degrees(np.asarray(measured) - np.asarray(reference))
    rel = t - t[0]
    out = {joint: [] for joint in JOINTS}
    step = float(np.median(np.diff(rel))) if len(rel) > 1 else 0.0
    # A cycle counts when the recording covers it to within 5 % (its last sample is one
    # step before its end).
    for c in range(int((rel[-1] + step) / period + 0.05)):
        sel = (rel >= c * period) & (rel < (c + 1) * period)
        # A cycle without samples (the recording stood still) is NaN, so the list's
        # index stays the cycle's.
        rmse = np.sqrt(np.mean(err[sel] ** 2, axis=0)) if sel.any() else (math.nan,) * 2
        for j, joint in enumerate(JOINTS):
            out[joint].append(float(rmse[j]))
    return out


def summarize(data, period, ramp, settle_cycles=1):
    """Tracking metrics over the steady part of a recording (after ramp + settle)."""
    t = data[:, 0] - data[0, 0]
    keep = t >= ramp + settle_cycles * period
    ref = data[keep][:, 1:3]
    meas = data[keep][:, 3:5]
    metrics = tracking_metrics(t[keep], ref, meas, period_s=period)
    pressures = data[keep][:, 7:13]
    metrics.update(
        {
            'cycle_rmse_deg': cycle_rmse_deg(t[keep], ref, meas, period),
            'period_s': period,
            'cycles_evaluated': float((t[keep][-1] - t[keep][0]) / period),
            'peak_pressure_pa': float(pressures.max()),
            'rms_pressure_pa': float(math.sqrt(float(np.mean(pressures**2)))),
            'clamped_step_share': float(np.mean(data[keep][:, 13] > 0)),
            'control_steps': int(keep.sum()),
        }
    )
    return metrics


def write_results(out_dir, data, metrics, title):
    """Write trace.csv, metrics.json and excursion.png into ``out_dir``."""
    from airgait_bringup.plots import plot_excursions

    np.savetxt(
        os.path.join(out_dir, 'trace.csv'),
        data,
        delimiter=',',
        header=','.join(COLUMNS),
        comments='',
    )
    with open(os.path.join(out_dir, 'metrics.json'), 'w', encoding='utf-8') as handle:
        json.dump(metrics, handle, indent=2, sort_keys=True)
    t = data[:, 0] - data[0, 0]
    plot_excursions(
        os.path.join(out_dir, 'excursion.png'),
        t,
        data[:, 1:3],
        data[:, 3:5],
        title,
        metrics=metrics,
    )


def format_metrics(metrics):
    """Two lines a person can read: RMSE and time shift per joint."""
    lines = []
    for joint in ('hip', 'knee'):
        m = metrics[joint]
        shift = m['time_shift_ms']
        peak = m['peak_excursion_error_pct']
        shift_text = '    n/a' if shift is None else f'{shift:7.1f} ms'
        peak_text = '  n/a' if peak is None else f'{peak:+6.1f} %'
        lines.append(
            f'  {joint:5s} RMSE {m["rmse_deg"]:6.2f} deg   time shift {shift_text}'
            f'   peak excursion error {peak_text}'
        )
    return '\n'.join(lines)


def main(args):
    """Entry point of ``airgait demo``."""
    install_sigterm_as_interrupt()
    out_dir = results_folder(args.results, 'demo')
    print(f'airgait demo: results in {out_dir}')
    # A Ctrl-C or a failed node ends here too: `airgait` reports it (cli.main), and
    # run_live has already stopped every node.
    extra = []
    if getattr(args, 'console', False):
        extra.append(
            NodeSpec(
                'airgait_bringup',
                'console',
                [os.path.join(config_dir(), 'console.yaml')],
                {'port': args.console_port, 'trials_dir': os.path.join(out_dir, 'trials')},
            )
        )
        print(
            f'console: http://127.0.0.1:{args.console_port}/ (trials in {out_dir}/trials); '
            'the graph keeps walking after the evaluated cycles until Ctrl-C'
        )
    data, period, ramp = run_live(
        out_dir, cycles=args.cycles, period_s=args.period, extra_specs=extra, hold=bool(extra)
    )
    metrics = summarize(data, period, ramp)
    metrics['results'] = out_dir
    write_results(
        out_dir, data, metrics, f'Couple control, simulated leg, {period:g} s gait cycle'
    )
    print(
        f'tracking over {metrics["cycles_evaluated"]:.1f} cycles of {period:g} s '
        f'(after the start ramp and one settling cycle):'
    )
    print(format_metrics(metrics))
    print(
        f'  peak pressure {metrics["peak_pressure_pa"] / 1e3:.0f} kPa, clamped steps '
        f'{100 * metrics["clamped_step_share"]:.1f} %'
    )
    print(f'wrote {os.path.join(out_dir, "metrics.json")} and excursion.png')
    return 0
