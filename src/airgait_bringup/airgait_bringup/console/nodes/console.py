"""console: the operator's web page for a gait session, served from the graph's machine.

The node listens to ``controller_state``, ``gait_reference`` and ``/diagnostics`` and
hands each message to :class:`airgait_bringup.console.live.LiveState`; a streaming thread sends
the page a frame ``stream_rate_hz`` times a second; the web server runs in threads of
its own (:mod:`airgait_bringup.console.server`).  Every control goes to a node's own interface:
``set_parameters`` of ``gait_reference`` and ``couple_controller`` (their range and rule
checks decide, and a refusal comes back with their reason), ``~/estop`` and
``~/reset_estop`` of the plant boundary (``hw_bridge`` or ``sim_plant``).  Nothing in the
control loop waits on the console: its subscriptions are best effort, and a slow page only
loses its own frames.
"""

import json
import math
import os
import queue
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from airgait_bringup.console import trials
from airgait_bringup.console.access import check_bind
from airgait_bringup.console.live import LiveState, RegulatorEstimate
from airgait_bringup.console.server import ConsoleServer
from airgait_bringup.console.stream import Broadcaster
from airgait_common.errors import InputError
from airgait_common.node_helpers import ParameterSet, guarded_setup, run_node
from airgait_common.param_spec import spec_of
from airgait_msgs.msg import CoupleControllerState, GaitReference

NODE_NAME = 'console'

# Best effort and shallow: a console that falls behind loses samples, never slows a
# publisher in the loop.  The depth bounds how far behind it can show the leg: the
# oldest queued sample is taken first, so a console short of CPU shows the leg at most
# 20 samples late: 0.1 s at 200 Hz controller_state.
WATCH_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=20, reliability=ReliabilityPolicy.BEST_EFFORT
)

#: The run-time parameters the page's controls set, per node role, and their types.
CONTROLS = {
    'gait': {'period_s': float, 'amplitude_scale': float, 'walking': bool},
    'controller': {'mode': str, 'base_force_n': float},
}
#: Further parameters read for the display (the regulator model of the estimate).
WATCHED = {'controller': ('regulator_tau_s', 'regulator_dead_time_s')}


def web_dir():
    """Folder of the page: package data next to the console's modules (installed or not)."""
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'web')


def _to_parameter_value(kind, value):
    """A ParameterValue of the declared kind, or raise InputError naming the problem."""
    out = ParameterValue()
    if kind is bool:
        if not isinstance(value, bool):
            raise InputError(f'expected true or false, got {value!r}')
        out.type, out.bool_value = ParameterType.PARAMETER_BOOL, value
    elif kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f'expected a number, got {value!r}')
        out.type, out.double_value = ParameterType.PARAMETER_DOUBLE, float(value)
    else:
        if not isinstance(value, str):
            raise InputError(f'expected text, got {value!r}')
        out.type, out.string_value = ParameterType.PARAMETER_STRING, value
    return out


def _from_parameter_value(value):
    kind = value.type
    if kind == ParameterType.PARAMETER_BOOL:
        return value.bool_value
    if kind == ParameterType.PARAMETER_DOUBLE:
        return value.double_value
    if kind == ParameterType.PARAMETER_INTEGER:
        return value.integer_value
    if kind == ParameterType.PARAMETER_STRING:
        return value.string_value
    return None


class ConsoleNode(Node):
    """The console: live state for the page, and the page's controls sent to the nodes."""

    def __init__(self, *, node_name=NODE_NAME, namespace=None, **kwargs):
        super().__init__(node_name, namespace=namespace, **kwargs)
        self.server = None
        self._stream_thread = None
        self._stop = threading.Event()
        self._recorder = None
        self._trial = None
        self._jobs = queue.Queue()
        self._record_lock = threading.Lock()
        guarded_setup(self, self._setup)

    def _setup(self):
        ps = self.params = ParameterSet(self)
        v = ps.declare_spec(spec_of(NODE_NAME))
        host, port, token = v['host'], v['port'], v['token']
        if not token:
            token = os.environ.get('AIRGAIT_CONSOLE_TOKEN', '')
        check_bind(host, token)
        rate, history, cycles = v['stream_rate_hz'], v['history_s'], v['metrics_cycles']
        self.nodes = {'gait': v['gait_node'], 'controller': v['controller_node']}
        plant = v['plant_node']
        self.trials_dir = os.path.abspath(os.path.expanduser(v['trials_dir']))
        self.timeout_s = v['service_timeout_s']
        max_clients, queue_frames = v['max_clients'], v['client_queue_frames']
        control_rate = v['control_rate_per_s']
        self.plant = plant
        self.live = LiveState(
            history_s=history, metrics_cycles=cycles, bridge_name=f'/{plant.rsplit("/", 1)[-1]}:'
        )
        self._regulator_model = None
        self.create_subscription(
            CoupleControllerState, 'controller_state', self._on_state, WATCH_QOS
        )
        self.create_subscription(GaitReference, 'gait_reference', self._on_reference, WATCH_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self._estop = self.create_client(Trigger, f'{plant}/estop')
        self._reset = self.create_client(Trigger, f'{plant}/reset_estop')
        self._set = {
            role: self.create_client(SetParameters, f'{name}/set_parameters')
            for role, name in self.nodes.items()
        }
        self._get = {
            role: self.create_client(GetParameters, f'{name}/get_parameters')
            for role, name in self.nodes.items()
        }
        self._describe = {
            role: self.create_client(DescribeParameters, f'{name}/describe_parameters')
            for role, name in self.nodes.items()
        }
        self._controls = {role: {} for role in self.nodes}
        self._ranges = {role: {} for role in self.nodes}
        self.create_timer(0.5, self._poll_parameters)
        self.create_timer(0.05, self._run_jobs)
        self.broadcaster = Broadcaster(max_clients, queue_frames)
        self.server = ConsoleServer(
            host, port, self, web_dir(), token, self.broadcaster, control_rate_per_s=control_rate
        )
        self.server.start()
        self._stream_thread = threading.Thread(
            target=self._stream, args=(rate,), name='console-stream', daemon=True
        )
        self._stream_thread.start()
        shown = 'localhost' if host in ('127.0.0.1', '::1', 'localhost') else host
        self.get_logger().info(
            f'console on http://{shown}:{self.server.port}/'
            + ('?token=...' if token else '')
            + f' (plant {plant}, trials in {self.trials_dir})'
        )

    # -- graph -> LiveState ----------------------------------------------------------------

    def _on_state(self, msg):
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.live.on_controller_state(
            t,
            msg.reference_position_rad,
            msg.measured_position_rad,
            msg.pressure_pa,
            msg.commanding,
            msg.mode,
            msg.status,
            msg.clamped,
            msg.feedback_gain,
        )

    def _on_reference(self, msg):
        self.live.on_reference(msg.period_s, msg.phase)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            level = status.level
            if isinstance(level, bytes):
                level = int.from_bytes(level, 'little')
            self.live.on_diagnostics(
                status.name, level, status.message, {kv.key: kv.value for kv in status.values}
            )

    def _poll_parameters(self):
        """Read the controls' current values (and once, their ranges) without waiting."""
        for role, client in self._get.items():
            if not client.service_is_ready():
                continue
            names = list(CONTROLS[role]) + list(WATCHED.get(role, ()))
            future = client.call_async(GetParameters.Request(names=names))
            future.add_done_callback(lambda f, r=role, n=names: self._got_parameters(r, n, f))
            describe = self._describe[role]
            if not self._ranges[role] and describe.service_is_ready():
                future = describe.call_async(
                    DescribeParameters.Request(names=list(CONTROLS[role]))
                )
                future.add_done_callback(lambda f, r=role: self._got_ranges(r, f))

    def _got_parameters(self, role, names, future):
        result = future.result()
        if result is None or len(result.values) != len(names):
            return
        values = {n: _from_parameter_value(v) for n, v in zip(names, result.values, strict=True)}
        self._controls[role] = values
        if role == 'controller':
            tau, dead = values.get('regulator_tau_s'), values.get('regulator_dead_time_s')
            if (
                isinstance(tau, float)
                and isinstance(dead, float)
                and (tau, dead) != self._regulator_model
                and tau > 0.0
                and dead >= 0.0
            ):
                self._regulator_model = (tau, dead)
                self.live.regulator = RegulatorEstimate(tau, dead)
        self._publish_controls()

    def _got_ranges(self, role, future):
        result = future.result()
        if result is None:
            return
        ranges = {}
        for d in result.descriptors:
            if d.floating_point_range:
                r = d.floating_point_range[0]
                ranges[d.name] = {'min': r.from_value, 'max': r.to_value}
            elif d.additional_constraints:
                ranges[d.name] = {'constraints': d.additional_constraints}
        self._ranges[role] = ranges
        self._publish_controls()

    def _publish_controls(self):
        controls = {}
        for role, name in self.nodes.items():
            controls[role] = {
                'node': name,
                'values': dict(self._controls[role]),
                'ranges': dict(self._ranges[role]),
            }
        self.live.set_controls(controls)

    # -- streaming thread ------------------------------------------------------------------

    def _stream(self, rate_hz):
        period = 1.0 / rate_hz
        next_t = time.monotonic()
        next_metrics = next_t
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_metrics:
                self.live.update_metrics()
                next_metrics = now + 0.5
            frame = self.live.frame()
            frame['stream'] = {
                'clients': self.broadcaster.clients,
                'dropped_frames': self.broadcaster.dropped(),
            }
            self.broadcaster.publish(dumps(frame))
            next_t += period
            delay = next_t - time.monotonic()
            if delay < -period:
                next_t = time.monotonic()  # fell behind (machine stalled): do not burst
            self._stop.wait(max(delay, 0.0))

    # -- Backend (called from the web server's threads) ------------------------------------

    def snapshot(self):
        """Everything the page shows, with the whole kept history (a page that connects)."""
        frame = self.live.frame(full=True)
        frame['stream'] = {
            'clients': self.broadcaster.clients,
            'dropped_frames': self.broadcaster.dropped(),
        }
        return json.loads(dumps(frame))

    def _call(self, client, request, what):
        """Call a service and wait (this thread only) up to service_timeout_s."""
        if not client.service_is_ready() and not client.wait_for_service(
            timeout_sec=self.timeout_s
        ):
            return None, f'{what}: no service {client.srv_name} (is the node running?)'
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        if not done.wait(self.timeout_s):
            future.cancel()
            return None, f'{what}: {client.srv_name} did not answer within {self.timeout_s:g} s'
        return future.result(), None

    def estop(self):
        """Latch the boundary's e-stop first, then let the reference ramp back to standing."""
        received_unix_s = time.time()
        t0 = time.monotonic()
        result, problem = self._call(self._estop, Trigger.Request(), 'e-stop')
        took_ms = (time.monotonic() - t0) * 1e3
        if problem:
            self.get_logger().error(f'E-STOP NOT CONFIRMED: {problem}')
            return 503, {'ok': False, 'message': f'E-STOP NOT CONFIRMED: {problem}'}
        self.get_logger().error(
            f'emergency stop from the console: {result.message} ({took_ms:.1f} ms)'
        )
        # Not waited on: the vent is what matters, the reference only stops for the reset.
        self._send_parameter('gait', 'walking', False)
        return (200 if result.success else 500), {
            'ok': bool(result.success),
            'message': result.message,
            'took_ms': took_ms,
            'received_unix_s': received_unix_s,
        }

    def reset_estop(self):
        """Clear the e-stop through the boundary's own checks, only with the walk stopped."""
        # Asked now, not the last poll: the reference must stand when the muscles refill.
        result, problem = self._call(
            self._get['gait'], GetParameters.Request(names=['walking']), 'reset'
        )
        if problem:
            return 503, {'ok': False, 'message': problem}
        walking = _from_parameter_value(result.values[0]) if len(result.values) == 1 else None
        if walking is not False:
            return 409, {
                'ok': False,
                'message': 'stop walking first: the reset is only '
                'offered while gait_reference stands (walking false)',
            }
        result, problem = self._call(self._reset, Trigger.Request(), 'reset')
        if problem:
            return 503, {'ok': False, 'message': problem}
        self.get_logger().warning(f'e-stop reset from the console: {result.message}')
        return (200 if result.success else 409), {
            'ok': bool(result.success),
            'message': result.message,
        }

    def set_walking(self, walking):
        """Start or stop walking through gait_reference's ramp."""
        return self.set_parameter('gait', 'walking', walking)

    def set_parameter(self, node, name, value):
        """Set one of the controls' parameters through the node's set_parameters."""
        kinds = CONTROLS.get(node)
        if kinds is None or name not in kinds:
            allowed = ', '.join(f'{r}.{n}' for r, names in CONTROLS.items() for n in names)
            return 400, {
                'ok': False,
                'message': f'not a console control: {node}.{name} (the controls are {allowed})',
            }
        try:
            pvalue = _to_parameter_value(kinds[name], value)
        except InputError as exc:
            return 400, {'ok': False, 'message': f'{name}: {exc}'}
        request = SetParameters.Request(parameters=[Parameter(name=name, value=pvalue)])
        result, problem = self._call(self._set[node], request, f'{self.nodes[node]}')
        if problem:
            return 503, {'ok': False, 'message': problem}
        outcome = result.results[0] if result.results else None
        if outcome is None or not outcome.successful:
            reason = outcome.reason if outcome is not None else 'no result'
            return 409, {
                'ok': False,
                'message': f'{self.nodes[node]} refused {name} = {value!r}: {reason}',
            }
        self._controls[node] = {**self._controls[node], name: value}
        self._publish_controls()
        self.get_logger().info(f'{self.nodes[node]}: {name} = {value!r}')
        return 200, {'ok': True, 'message': f'{self.nodes[node]}: {name} = {value!r}'}

    def _send_parameter(self, node, name, value):
        client = self._set[node]
        if client.service_is_ready():
            request = SetParameters.Request(
                parameters=[
                    Parameter(name=name, value=_to_parameter_value(CONTROLS[node][name], value))
                ]
            )
            client.call_async(request)

    def start_recording(self, name, notes):
        """Start recording every topic of the graph to a new trial's MCAP bag."""
        try:
            name = trials.check_name(name)
            notes = trials.check_notes(notes)
        except InputError as exc:
            return 400, {'ok': False, 'message': str(exc)}
        with self._record_lock:
            if self._trial is not None:
                return 409, {'ok': False, 'message': f'already recording {self._trial["name"]}'}
            try:
                os.makedirs(self.trials_dir, exist_ok=True)
                folder = trials.new_folder(self.trials_dir, name)
            except OSError as exc:
                return 500, {'ok': False, 'message': f'cannot create the trial folder: {exc}'}
            meta = {
                'name': name,
                'notes': notes,
                'state': 'recording',
                'started_unix_s': time.time(),
                'folder': folder,
                'report_command': f'airgait report {os.path.join(folder, "bag")} '
                f'--ramp {trials.REPORT_RAMP_S:g} '
                f'--settle-cycles {trials.REPORT_SETTLE_CYCLES:g}',
            }
            trials.write_meta(folder, meta)
            ok, problem = self._in_executor(lambda: self._open_bag(folder))
            if not ok:
                meta.update(state='failed', error=problem)
                trials.write_meta(folder, meta)
                return 500, {'ok': False, 'message': f'cannot record: {problem}'}
            self._trial = meta
        self.live.set_recording({'name': name, 'started_unix_s': meta['started_unix_s']})
        self.get_logger().info(f'recording trial {name} to {folder}')
        return 200, {'ok': True, 'message': f'recording {name}'}

    def stop_recording(self):
        """Finish the bag, then make the trial's report in the background."""
        with self._record_lock:
            meta = self._trial
            if meta is None:
                return 409, {'ok': False, 'message': 'not recording'}
            ok, counts = self._in_executor(self._close_bag)
            self._trial = None
        meta.update(state='reporting', stopped_unix_s=time.time(), messages=counts if ok else {})
        trials.write_meta(meta['folder'], meta)
        self.live.set_recording(None)
        threading.Thread(
            target=self._report, args=(meta,), name='console-report', daemon=True
        ).start()
        return 200, {
            'ok': True,
            'message': f'stopped {meta["name"]}: '
            f'{sum(meta["messages"].values())} messages; making its report',
        }

    def _report(self, meta):
        figures = trials.make_report(meta['folder'])
        if 'error' in figures:
            meta.update(state='no report', error=figures['error'])
        else:
            meta.update(state='done', figures=figures)
        trials.write_meta(meta['folder'], meta)
        self.get_logger().info(f'trial {meta["name"]}: {meta["state"]}')

    def trials(self):
        """The recorded trials, newest first."""
        return trials.list_trials(self.trials_dir)

    def trial_file(self, trial_id, name):
        """A report file of a listed trial, or None."""
        return trials.trial_path(self.trials_dir, trial_id, 'report', name)

    # -- bag recorder, run in the executor's thread ----------------------------------------

    def _in_executor(self, job):
        """Run ``job()`` in the executor's thread (where the recorder's callbacks run)."""
        done = threading.Event()
        box = {}

        def run():
            try:
                box['result'] = (True, job())
            except Exception as exc:  # noqa: BLE001 - reported to the page, not raised
                box['result'] = (False, f'{type(exc).__name__}: {exc}')
            done.set()

        self._jobs.put(run)
        if not done.wait(max(self.timeout_s, 5.0)):
            return False, 'the console node did not run the request (is it spinning?)'
        return box['result']

    def _run_jobs(self):
        while True:
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                return
            job()

    def _open_bag(self, folder):
        from airgait_bringup.bag import BagRecorder

        recorder = BagRecorder(
            os.path.join(folder, 'bag'),
            context=self.context,
            node_name=f'{self.get_name()}_bag_recorder',
            namespace=self.get_namespace(),
        )
        self.executor.add_node(recorder)
        self._recorder = recorder

    def _close_bag(self):
        recorder, self._recorder = self._recorder, None
        if recorder is None:
            return {}
        self.executor.remove_node(recorder)
        counts = dict(recorder.counts)
        recorder.destroy_node()
        return counts

    # -- shutdown --------------------------------------------------------------------------

    def destroy_node(self):
        """Finish a recording, stop the page's threads, then destroy the node."""
        self._stop.set()
        if self._recorder is not None:
            recorder, self._recorder = self._recorder, None
            try:
                if self.executor is not None:
                    self.executor.remove_node(recorder)
            finally:
                recorder.destroy_node()
        if self.server is not None:
            self.server.stop()
            self.server = None
        if self._stream_thread is not None:
            self._stream_thread.join(2.0)
        return super().destroy_node()


def dumps(frame) -> str:
    """JSON of a frame, with non-finite numbers as null (JSON has no NaN)."""
    return json.dumps(_finite(frame), separators=(',', ':'))


def _finite(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def main(args=None):
    """Run the console until SIGINT/SIGTERM."""
    return run_node(ConsoleNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
