"""Live-graph figures of `airgait bench`: couple_controller in its own process.

gait_reference and sim_plant run as the base graph, couple_controller is restarted per
configuration (rate x executor x trigger) on a ROS domain of its own, and the bench reads
``pressure_command`` and ``joint_states`` with their DDS timestamps: rate, period
deviation, end-to-end latency (the command's header carries the stamp of the sample it
was computed from) and the CPU share of each process.
"""

import os
import time

import numpy as np

from airgait_bringup.bench_timing import stats
from airgait_bringup.domain import claim_domain_id

RATES_HZ = (200.0, 500.0, 1000.0)
EXECUTORS = ('single_threaded', 'events')
TRIGGERS = ('timer', 'joint_states')
_POLL_S = 0.005  # how often the bench takes the messages waiting for it


def config_fields(config):
    """``(rate_hz, executor, trigger, mode, joint_states_hz)`` of a live configuration.

    A configuration is ``(rate_hz, executor, trigger[, mode[, joint_states_hz]])``: mode
    ``couple`` and sim_plant's shipped ``publish_rate_hz`` (``None``) unless it says
    otherwise.
    """
    rate, executor, trigger, *rest = config
    mode = rest[0] if rest else 'couple'
    joint_hz = float(rest[1]) if len(rest) > 1 and rest[1] is not None else None
    return float(rate), executor, trigger, mode, joint_hz


def run_label(trigger, executor, rate_hz, mode, joint_hz=None):
    """``timer-events-200hz-couple`` (``-js200hz`` with a joint_states rate): logs, files."""
    label = f'{trigger}-{executor}-{rate_hz:g}hz-{mode}'
    return label if joint_hz is None else f'{label}-js{joint_hz:g}hz'


def _proc_cpu_s(pid='self'):
    """CPU time (user + system) a process has used, s."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as handle:
        fields = handle.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _machine_busy_s():
    """CPU time the whole machine spent busy (all cores), s."""
    with open('/proc/stat', encoding='ascii') as handle:
        values = [int(v) for v in handle.readline().split()[1:]]
    idle = values[3] + (values[4] if len(values) > 4 else 0)
    return (sum(values[:8]) - idle) / os.sysconf('SC_CLK_TCK')


class _Recorder:
    """Bench-side readers of pressure_command and joint_states, polled without an executor.

    The messages wait in deep DDS reader queues and :meth:`poll` takes them every few ms
    (as ``rclpy.wait_for_message`` does), so the bench costs the graph little CPU; the
    receipt time is the DDS reception timestamp, not the time of the poll.
    """

    def __init__(self, node):
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from airgait_msgs.msg import MusclePressures

        self.commands = []  # (header stamp ns, DDS source ns, DDS receipt ns)
        self.samples = []  # joint_states DDS source ns
        deep = {'history': HistoryPolicy.KEEP_LAST, 'depth': 2000}
        self._cmd = node.create_subscription(
            MusclePressures,
            'pressure_command',
            lambda _: None,
            QoSProfile(reliability=ReliabilityPolicy.RELIABLE, **deep),
        )
        # Serialized (raw): only the DDS source time is needed, not the fields.
        self._js = node.create_subscription(
            JointState,
            'joint_states',
            lambda _: None,
            QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, **deep),
            raw=True,
        )

    def poll(self):
        """Take every message waiting in the reader queues."""
        with self._cmd.handle:
            while taken := self._cmd.handle.take_message(self._cmd.msg_type, False):
                stamp, info = taken[0].header.stamp, taken[1]
                self.commands.append(
                    (
                        stamp.sec * 1_000_000_000 + stamp.nanosec,
                        info['source_timestamp'],
                        info['received_timestamp'],
                    )
                )
        with self._js.handle:
            while taken := self._js.handle.take_message(self._js.msg_type, True):
                self.samples.append(taken[1]['source_timestamp'])

    def clear(self):
        """Take and forget everything received so far."""
        self.poll()
        self.commands = []
        self.samples = []


def analyze_live(commands, samples, rate_hz):
    """Period, rate and latency statistics of one live run.

    Parameters
    ----------
    commands : array_like, shape (N, 3)
        Per pressure_command: header stamp (= the stamp of its joint_states sample),
        DDS source time (publication), DDS receipt time here; ns on the system clock.
    samples : array_like, shape (M,)
        DDS source times of joint_states, ns.
    rate_hz : float
        The controller's nominal rate.
    """
    c = np.asarray(commands, dtype=np.int64).reshape(-1, 3)
    s = np.asarray(samples, dtype=np.int64)
    period_ms = 1e3 / rate_hz
    out = {'commands': int(len(c)), 'nominal_period_ms': period_ms}
    if len(c) >= 2:
        src = np.sort(c[:, 1])
        span_s = (src[-1] - src[0]) * 1e-9
        out['rate_hz'] = float((len(src) - 1) / span_s) if span_s > 0 else float('nan')
        seconds = ((src - src[0]) // 1_000_000_000).astype(int)
        counts = np.bincount(seconds)[:-1] if seconds[-1] >= 1 else np.array([])
        out['rate_1s_hz'] = stats(counts)
        intervals = np.diff(src) * 1e-6
        out['period_ms'] = stats(intervals)
        out['period_dev_ms'] = stats(np.abs(intervals - period_ms))
    else:
        out['rate_hz'] = float('nan')
        out['rate_1s_hz'] = out['period_ms'] = out['period_dev_ms'] = stats([])
    out['latency_ms'] = stats((c[:, 2] - c[:, 0]) * 1e-6)  # sample -> receipt
    out['controller_side_ms'] = stats((c[:, 1] - c[:, 0]) * 1e-6)  # sample -> publish
    out['transport_ms'] = stats((c[:, 2] - c[:, 1]) * 1e-6)  # publish -> receipt
    if len(s) >= 2:
        span = (s.max() - s.min()) * 1e-9
        out['joint_states_hz'] = float((len(s) - 1) / span) if span > 0 else float('nan')
    else:
        out['joint_states_hz'] = float('nan')
    return out


class _SleepProbe:
    """A plain thread sleeping 1 ms at a time: how late this machine wakes anything up."""

    def __init__(self, period_s=0.001):
        import threading

        self.period_s = period_s
        self.lateness_ms = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _loop(self):
        clock = time.perf_counter_ns
        want = self.period_s * 1e9
        late = self.lateness_ms
        while not self._stop.is_set():
            t0 = clock()
            time.sleep(self.period_s)
            late.append((clock() - t0 - want) * 1e-6)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        return False


class LiveBench:
    """The base graph (gait_reference, sim_plant) plus a bench node, on a private domain.

    :meth:`base_specs` and :meth:`controller_spec` say which processes run; a subclass
    swaps them (the rclpy floor, :mod:`airgait_bringup.bench_floor`).
    """

    logs = 'logs'  # folder of the process logs under out_dir

    def __init__(
        self,
        out_dir,
        log=print,
        domain_id=None,
        start_timeout_s=30.0,
        joint_states_hz=None,
    ):
        self.out_dir = out_dir
        # sim_plant's joint_states rate (None: as shipped), a whole fraction of its ticks.
        self.joint_states_hz = joint_states_hz
        self.log = log
        # A free id of its own (locked while the bench runs), whatever the shell's is.
        self._claim = claim_domain_id({}) if domain_id is None else None
        self.domain_id = self._claim.domain_id if domain_id is None else domain_id
        self.start_timeout_s = start_timeout_s
        self.env = dict(
            os.environ,
            ROS_DOMAIN_ID=str(self.domain_id),
            ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        )
        self.base = None
        self.context = None

    def __enter__(self):
        import rclpy

        from airgait_bringup.graph import NodeGraph
        from airgait_common.config_files import config_dir
        from airgait_common.param_spec import node_parameters

        self.config = config_dir()
        self.reference_hz = float(node_parameters(self.config, 'gait_reference')['rate_hz'])
        self._saved_range = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        try:
            context = rclpy.Context()
            rclpy.init(
                context=context,
                domain_id=self.domain_id,
                signal_handler_options=rclpy.signals.SignalHandlerOptions.NO,
            )
            self.context = context
            self.node = rclpy.create_node('airgait_bench', context=context)
            self.recorder = _Recorder(self.node)
            self.base = NodeGraph(
                self.base_specs(), os.path.join(self.out_dir, self.logs, 'base'), self.env
            )
            self.base.start()
            self._spin_until(
                lambda: len(self.recorder.samples) > 50,
                f'{self.base.specs[-1].name} never published joint_states',
            )
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc):
        import rclpy

        if self.base is not None:
            self.base.stop()
        if self.context is not None:
            if hasattr(self, 'node'):
                self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)
            self.context = None
        if self._saved_range is None:
            os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
        else:
            os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = self._saved_range
        if self._claim is not None:
            self._claim.handle.close()
        return False

    def _spin_for(self, seconds, graphs=()):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            time.sleep(_POLL_S)
            self.recorder.poll()
            self._check_alive(graphs)

    def _spin_until(self, done, what, graphs=()):
        end = time.monotonic() + self.start_timeout_s
        while not done():
            if time.monotonic() > end:
                raise RuntimeError(f'{what} within {self.start_timeout_s:g} s')
            time.sleep(_POLL_S)
            self.recorder.poll()
            self._check_alive(graphs)

    def _check_alive(self, graphs):
        for graph in (self.base, *graphs):
            dead = graph.dead()
            if dead:
                name, code = next(iter(dead.items()))
                raise RuntimeError(f'{name} exited with status {code}:\n{graph.log_tail(name)}')

    def base_specs(self):
        """The processes that run through every configuration: gait_reference, sim_plant."""
        from airgait_bringup.graph import NodeSpec

        rate = None
        if self.joint_states_hz is not None:
            from airgait_common.param_spec import node_parameters

            tick_hz = node_parameters(self.config, 'sim_plant')['publish_rate_hz']
            decimation = round(tick_hz / self.joint_states_hz)
            if decimation < 1 or abs(tick_hz / decimation - self.joint_states_hz) > 1e-6:
                raise ValueError(
                    f'joint_states at {self.joint_states_hz:g} Hz: not a whole fraction of '
                    f"sim_plant's {tick_hz:g} Hz ticks"
                )
            rate = {'joint_states_decimation': decimation}
        return [
            NodeSpec(
                pkg,
                name,
                [os.path.join(self.config, f'{name}.yaml')],
                rate if name == 'sim_plant' else None,
            )
            for pkg, name in (('airgait_control', 'gait_reference'), ('airgait_sim', 'sim_plant'))
        ]

    def controller_spec(self, rate_hz, executor, trigger, mode):
        """The process restarted per configuration: couple_controller."""
        from airgait_bringup.graph import NodeSpec

        return NodeSpec(
            'airgait_control',
            'couple_controller',
            [os.path.join(self.config, 'couple_controller.yaml')],
            {'rate_hz': float(rate_hz), 'executor': executor, 'trigger': trigger, 'mode': mode},
        )

    def run(
        self, rate_hz, executor, trigger, seconds, warmup_s, keep_commands=False, mode='couple'
    ):
        """Start the controller with this configuration, measure it, stop it."""
        from airgait_bringup.graph import NodeGraph

        spec = self.controller_spec(rate_hz, executor, trigger, mode)
        label = run_label(trigger, executor, rate_hz, mode, self.joint_states_hz)
        ctrl = NodeGraph([spec], os.path.join(self.out_dir, self.logs, label), self.env)
        ctrl.start()
        try:
            self.recorder.clear()
            self._spin_until(
                lambda: len(self.recorder.commands) > 0, f'{spec.name} never commanded', (ctrl,)
            )
            self._spin_for(warmup_s, (ctrl,))
            pids = {name: p.pid for name, p in (*self.base.procs.items(), *ctrl.procs.items())}
            cpu0 = {name: _proc_cpu_s(pid) for name, pid in pids.items()}
            cpu0['bench'] = _proc_cpu_s()
            busy0, wall0 = _machine_busy_s(), time.monotonic()
            self.recorder.clear()
            with _SleepProbe() as probe:
                self._spin_for(seconds, (ctrl,))
            wall = time.monotonic() - wall0
            busy = _machine_busy_s() - busy0
            cpu = {name: (_proc_cpu_s(pid) - cpu0[name]) / wall for name, pid in pids.items()}
            cpu['bench'] = (_proc_cpu_s() - cpu0['bench']) / wall
            commands, samples = self.recorder.commands, self.recorder.samples
            self.recorder.clear()
        finally:
            codes = ctrl.stop()
        result = analyze_live(commands, samples, rate_hz)
        result.update(
            {
                'rate_nominal_hz': float(rate_hz),
                'executor': executor,
                'trigger': trigger,
                'mode': mode,
                'joint_states_set_hz': self.joint_states_hz,
                'seconds': wall,
                'reference_hz': self.reference_hz,
                'cpu_share': {k: float(v) for k, v in cpu.items()},
                'machine_busy_cores': busy / wall,
                'other_load_cores': max(busy / wall - sum(cpu.values()), 0.0),
                'loadavg_1min': os.getloadavg()[0],
                'sleep_lateness_ms': stats(probe.lateness_ms),
                'exit_code': codes.get(spec.name),
            }
        )
        if keep_commands:
            result['raw_commands'] = commands
        return result


def _write_timing(out_dir, run, log):
    """The run's timing profile for the harness, as ``airgait timing`` writes it."""
    from airgait_bringup.live_timing import profile_from_commands, write_profile

    commands = run.pop('raw_commands')
    label = run_label(
        run['trigger'],
        run['executor'],
        run['rate_nominal_hz'],
        run.get('mode', 'couple'),
        run.get('joint_states_set_hz'),
    )
    try:
        profile = profile_from_commands(
            commands, run['rate_nominal_hz'], run['seconds'], source=f'airgait bench, {label}'
        )
    except RuntimeError as exc:
        log(f'    no timing profile: {exc}')
        return
    path = os.path.join(out_dir, f'live_timing-{label}.yaml')
    write_profile(path, profile, run)
    run['timing_profile'] = path


def by_joint_rate(items, joint_hz_of):
    """``(joint_hz, [item, ...])`` per distinct joint_states rate, in first-seen order."""
    groups = {}
    for item in items:
        groups.setdefault(joint_hz_of(item), []).append(item)
    return list(groups.items())


def failed_run(rate_hz, executor, trigger, mode, joint_hz, exc):
    """The record of a configuration that could not be measured."""
    return {
        'rate_nominal_hz': float(rate_hz),
        'executor': executor,
        'trigger': trigger,
        'mode': mode,
        'joint_states_set_hz': joint_hz,
        'error': str(exc),
    }


def live_graph(out_dir, plan, log=print):
    """Every live configuration of ``plan``; a failed one is recorded with its error.

    The base graph is started once per joint_states rate the configurations use.
    """
    runs = []
    configs = [config_fields(c) for c in plan.live_configs]
    for joint_hz, mine in by_joint_rate(configs, lambda c: c[4]):
        runs += _live_graph_at(out_dir, plan, mine, joint_hz, log)
    return runs


def _live_graph_at(out_dir, plan, configs, joint_hz, log):
    runs = []
    with LiveBench(out_dir, log, joint_states_hz=joint_hz) as bench:
        shown = 'as shipped' if joint_hz is None else f'at {joint_hz:g} Hz'
        log(f'  live graph on ROS_DOMAIN_ID {bench.domain_id} (LOCALHOST), joint_states {shown}')
        for rate, executor, trigger, mode, _ in configs:
            log(
                f'  couple_controller {rate:g} Hz, {executor}, trigger {trigger}, mode {mode}: '
                f'{plan.live_s:g} s'
            )
            try:
                runs.append(
                    bench.run(
                        rate,
                        executor,
                        trigger,
                        plan.live_s,
                        plan.live_warmup_s,
                        keep_commands=True,
                        mode=mode,
                    )
                )
                _write_timing(out_dir, runs[-1], log)
            except RuntimeError as exc:
                log(f'    failed: {exc}')
                runs.append(failed_run(rate, executor, trigger, mode, joint_hz, exc))
    return runs
