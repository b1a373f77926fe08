"""What every AIRGAIT node shares: parameter declaration, QoS per stream, the run loop."""

import faulthandler
import signal
import sys
import threading
import time

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.signals import SignalHandlerOptions

from airgait_common.commanders import Publisher
from airgait_common.realtime import apply_realtime, release_realtime, settings_from
from airgait_common.safety import SampleTime

# Potentiometer angles at up to 1 kHz: a late sample is worth less than the next one.
SENSOR_QOS = qos_profile_sensor_data
# Pressure commands, references and diagnostics state: every message counts.
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# Per-step diagnostics that get recorded: reliable with a second of history at 200 Hz, so
# a recorder that stalls briefly still receives every step.
STATE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=200,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Longest the middleware's teardown of a node may take before the process ends anyway, s.
TEARDOWN_TIMEOUT_S = 5.0
# Longest one spin_once of run_node's loop waits for work, s: how soon a stop is seen, and
# why an idle node never trips its stall trace (whose shortest useful time is above it).
SPIN_TIMEOUT_S = 0.05
_FLOAT = ParameterType.PARAMETER_DOUBLE
# Values of a node's read-only ``executor`` parameter (see run_node).
EXECUTORS = ('single_threaded', 'events')


class ParameterSet:
    """Declares a node's parameters once, with description, unit, range and mutability.

    ``values`` holds the current value of each declared parameter.  A runtime change is
    validated in rclpy's on-set callback (ranges, choices and the node's own cross-field
    rules, ``rule(values_after_change) -> str | None``) and applied in the post-set
    callback, once rclpy has stored it (``on_change`` listeners); read-only parameters
    are enforced by rclpy.  An integer given for a double parameter (``-p
    base_force_n:=150``, ``ros2 param set ... base_force_n 150``) is taken as that double,
    at start-up and at run time.
    """

    def __init__(self, node):
        self._node = node
        self.values = {}
        self._doubles = set()
        self._validators = []
        self._listeners = []
        self.requested = 0  # parameters in set requests (pre-set callback)
        self.applied = 0  # parameters stored (post-set callback)
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def declare_spec(self, spec):
        """Declare every parameter of ``spec`` (:class:`airgait_common.param_spec.NodeSpec`).

        Returns
        -------
        dict
            The value of each parameter after the node's overrides.
        """
        for p in spec.params:
            low, high = p.bounds if p.bounds is not None else (None, None)
            if p.type == 'double':
                self.float(
                    p.name, p.default, p.description, p.unit, low, high, read_only=p.read_only
                )
            elif p.type == 'int':
                self.int(p.name, p.default, p.description, low, high, read_only=p.read_only)
            elif p.type == 'bool':
                self.bool(p.name, p.default, p.description, read_only=p.read_only)
            else:
                self.string(
                    p.name, p.default, p.description, choices=p.choices, read_only=p.read_only
                )
        if 'cpu_affinity' in spec:
            # A bad CPU list stops the start-up with the reason (ValueError).
            from airgait_common.realtime import settings_from

            settings_from(self.values)
        return {name: self.values[name] for name in spec.names}

    def float(self, name, default, description, unit, low, high, *, read_only=False):
        """Declare a double parameter within [low, high] and return its value."""
        desc = ParameterDescriptor(
            name=name,
            type=_FLOAT,
            description=f'{description} [{unit}]',
            read_only=read_only,
            floating_point_range=[
                FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)
            ],
        )
        self._doubles.add(name)
        self._take_integer_override(name)
        return self._declare(name, float(default), desc)

    def int(self, name, default, description, low, high, *, read_only=False):
        """Declare an integer parameter within [low, high] and return its value."""
        desc = ParameterDescriptor(
            name=name,
            type=ParameterType.PARAMETER_INTEGER,
            description=description,
            read_only=read_only,
            integer_range=[IntegerRange(from_value=int(low), to_value=int(high), step=1)],
        )
        return self._declare(name, int(default), desc)

    def bool(self, name, default, description, *, read_only=False):
        """Declare a boolean parameter and return its value."""
        desc = ParameterDescriptor(
            name=name,
            type=ParameterType.PARAMETER_BOOL,
            description=description,
            read_only=read_only,
        )
        return self._declare(name, bool(default), desc)

    def string(self, name, default, description, *, choices=None, read_only=False):
        """Declare a string parameter (optionally one of ``choices``) and return its value."""
        text = description if not choices else f'{description} (one of {", ".join(choices)})'
        desc = ParameterDescriptor(
            name=name,
            type=ParameterType.PARAMETER_STRING,
            description=text,
            read_only=read_only,
            additional_constraints=text if choices else '',
        )
        value = self._declare(name, str(default), desc)
        if choices is not None:
            self._validators.append(_choice_rule(name, tuple(choices)))
            problem = _choice_rule(name, tuple(choices))({name: value})
            if problem:
                raise ValueError(problem)
        return value

    def add_rule(self, rule):
        """Add ``rule(values_after_change) -> problem or None`` for runtime changes."""
        self._validators.append(rule)

    def on_change(self, listener):
        """Call ``listener(values)`` after a runtime change was accepted."""
        self._listeners.append(listener)

    def _declare(self, name, default, desc):
        value = self._node.declare_parameter(name, default, desc).value
        self.values[name] = value
        return value

    def _take_integer_override(self, name):
        # rclpy types a command-line ``-p name:=150`` as an integer and refuses it for a
        # double parameter at declaration; rclpy has no public hook before that check,
        # so the override is converted here (the run-time path uses _pre_set).
        overrides = getattr(self._node, '_parameter_overrides', None)
        if isinstance(overrides, dict) and name in overrides:
            value = overrides[name].value
            if isinstance(value, int) and not isinstance(value, bool):
                overrides[name] = Parameter(name, value=float(value))

    def _pre_set(self, params):
        """Run time: an integer for a double parameter becomes that double.

        Also counts what is asked for: rclpy concatenates the lists that several pre-set
        callbacks return, so the node has this one only (see :class:`ParameterChangeCount`).
        """
        self.requested += len(params)
        return [
            Parameter(p.name, value=float(p.value))
            if p.name in self._doubles and p.type_ == Parameter.Type.INTEGER
            else p
            for p in params
        ]

    def _proposed(self, params):
        proposed = dict(self.values)
        for p in params:
            if p.name in self.values:
                proposed[p.name] = p.value
        return proposed

    def _on_set(self, params):
        """Validation only (rclpy: the on-set callback must not change the node)."""
        proposed = self._proposed(params)
        for rule in self._validators:
            problem = rule(proposed)
            if problem:
                self._node.get_logger().warning(f'rejected parameter change: {problem}')
                return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    def _post_set(self, params):
        """Apply an accepted change (rclpy has stored it)."""
        self.applied += len(params)
        if not any(p.name in self.values for p in params):
            return  # a declaration, not a change
        self.values = self._proposed(params)
        for listener in self._listeners:
            listener(self.values)


class ParameterChangeCount:
    """Counts the parameter changes a node was asked for and those it applied.

    Every ``set_parameters`` request passes rclpy's pre-set callback; only an applied
    change reaches its post-set callback.  The difference is what was refused, for any
    reason: unknown name, wrong type, out of range, read-only, or a node's own rule.  The
    counts are the node's :class:`ParameterSet`'s (``node.params``), whose callbacks see
    every request, taken from when this count is made: create it after the node declared
    its parameters (declaration is no change).
    """

    def __init__(self, node):
        ps = getattr(node, 'params', None)
        if not isinstance(ps, ParameterSet):
            ps = ParameterSet(node)  # its callbacks count (a second pre-set one would not do)
        self._ps = ps
        self._base = (ps.requested, ps.applied)

    @property
    def requested(self):
        """Parameter changes asked for since this count was made."""
        return self._ps.requested - self._base[0]

    @property
    def applied(self):
        """Parameter changes applied since this count was made."""
        return self._ps.applied - self._base[1]

    @property
    def refused(self):
        """Parameter changes refused since this count was made."""
        return self.requested - self.applied


def _choice_rule(name, choices):
    def rule(values):
        if values.get(name) not in choices:
            return f'{name}: expected one of {", ".join(choices)}, got {values.get(name)!r}'
        return None

    return rule


def make_executor(kind):
    """A new executor: ``'single_threaded'`` (rclpy's) or ``'events'`` (rclpy.experimental)."""
    if kind == 'events':
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind == 'single_threaded':
        return SingleThreadedExecutor()
    raise ValueError(f'executor: expected one of {", ".join(EXECUTORS)}, got {kind!r}')


def run_node(
    factory, args=None, executor_factory=SingleThreadedExecutor, *, prepare=None, spin=None
):
    """Init rclpy, build the node, spin until SIGINT/SIGTERM, then tear down cleanly.

    A node that declares a (read-only) ``executor`` parameter is spun by the executor it
    names (:func:`make_executor`); any other node by ``executor_factory()``.

    rclpy's own signal handlers shut the context down under a spinning executor, which
    can surface as an RCLError traceback; here SIGINT and SIGTERM only set a flag that
    the spin loop checks, and the node and rclpy are then torn down in order.  A node
    that must act on the way out (hw_bridge: vent) does it in ``before_teardown()``, still
    at its real-time priority; every thread then returns to normal scheduling
    (:func:`airgait_common.realtime.release_realtime`) before ``destroy_node`` and the
    middleware's teardown, so a middleware thread spinning at a real-time priority cannot
    keep the process from ending.  A node
    that cannot start (bad parameter, missing config) prints one line naming the
    problem and exits with status 2.  A node that declares ``stall_trace_s`` gets a
    :class:`StallTrace` on its executor's loop: a callback that holds the thread that long
    (or the thread kept off the CPU) writes every thread's stack to the node's log.

    Parameters
    ----------
    factory : callable
        Builds the node (no arguments).
    args : list of str, optional
        Command-line arguments for rclpy.
    executor_factory : callable
        Executor for nodes without an ``executor`` parameter.
    prepare : callable, optional
        ``prepare(node)`` once the node is built, before spinning (e.g. autostart).
    spin : callable, optional
        ``spin(node, executor, stop, stepped) -> status`` replaces the default loop; it
        must return when the ``stop`` event is set, and call ``stepped()`` before each
        ``spin_once`` (the stall trace).

    Returns
    -------
    int
        The process exit status.
    """
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    status = 0
    try:
        node = factory()
        if node.has_parameter('executor'):
            executor = make_executor(node.get_parameter('executor').value)
        else:
            executor = executor_factory()
        executor.add_node(node)
        if node.has_parameter('realtime_priority'):
            # Once the node is built and before anything runs (prepare may start an I/O
            # thread): the full collection here holds the GIL for tens of ms; threads
            # made later inherit the scheduling.
            values = {
                name: node.get_parameter(name).value
                for name in ('realtime_priority', 'cpu_affinity')
            }
            node.get_logger().info(f'scheduling: {apply_realtime(settings_from(values))}')
        if prepare is not None:
            prepare(node)
        trace = StallTrace(
            node.get_parameter('stall_trace_s').value if node.has_parameter('stall_trace_s') else 0
        )
        if 0.0 < trace.after_s < 2.0 * SPIN_TIMEOUT_S:
            raise StartupError(
                node.get_name(),
                f'stall_trace_s {trace.after_s:g} s: 0 (off) or at least '
                f'{2.0 * SPIN_TIMEOUT_S:g} s (an idle executor steps every {SPIN_TIMEOUT_S:g} s)',
            )
        try:
            if spin is not None:
                status = spin(node, executor, stop, trace.step)
            else:
                while not stop.is_set() and rclpy.ok():
                    trace.step()
                    executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        finally:
            trace.stop()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StartupError as exc:
        print(f'[{exc.node_name}] cannot start: {exc}', file=sys.stderr)
        status = 2
    finally:
        if node is not None:
            before_teardown = getattr(node, 'before_teardown', None)
            if before_teardown is not None:
                # What must still happen at the node's priority (hw_bridge: vent, close).
                before_teardown()
        released = release_realtime()
        # The middleware's teardown has hung here once in some hundred stops (a node
        # left running until SIGKILL): past the bound, every thread's stack goes to the
        # log and the process ends with status 1 rather than lingering.
        faulthandler.dump_traceback_later(TEARDOWN_TIMEOUT_S, exit=True)
        if node is not None:
            node.get_logger().info(f'teardown: {released}')
            node.destroy_node()
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return status


def guarded_setup(node, setup, *args):
    """Run ``setup(*args)`` in a node's constructor; turn a bad start into StartupError.

    A bad parameter, a missing or malformed config file or an impossible model value
    destroys the half-built node and raises :class:`StartupError` with the reason, which
    :func:`run_node` prints as one line instead of a traceback.
    """
    from airgait_common.errors import ConfigError, InputError

    try:
        setup(*args)
    except (
        InvalidParameterValueException,
        InvalidParameterTypeException,
        ConfigError,
        InputError,
        FileNotFoundError,
        ValueError,
    ) as exc:
        name = node.get_name()
        node.destroy_node()
        raise StartupError(name, str(exc)) from exc


class StartupError(RuntimeError):
    """A node could not start; the message says why (bad parameter, missing file...)."""

    def __init__(self, node_name, message):
        super().__init__(message)
        self.node_name = node_name


def publish_diagnostic(node, publisher, status):
    """Publish one DiagnosticStatus on ``/diagnostics``, stamped with the node's clock."""
    from diagnostic_msgs.msg import DiagnosticArray

    msg = DiagnosticArray()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.status = [status]
    publisher.publish(msg)


class StallTrace:
    """Every thread's Python stack in the node's log when its loop stops stepping.

    :meth:`step` is called at every step of the loop; when no step comes for
    ``after_s`` (at least three quarters of it), faulthandler's watchdog (a C thread, so
    it writes while the stalled thread holds the GIL) writes the stack of every thread to
    stderr, the node's log: where the loop was held, for the stalls that stop a node alone
    while the rest of the graph runs.  Re-arming costs about 60 µs (the watchdog thread is
    made anew), so a step re-arms only once a quarter of ``after_s`` has passed since the
    last.  ``after_s`` 0 turns it off.  One per process (faulthandler has one watchdog).
    """

    def __init__(self, after_s: float):
        self.after_s = float(after_s)
        self._armed_s = None

    def step(self) -> None:
        """The loop stepped: re-arm the watchdog if a quarter of its time has passed."""
        if self.after_s > 0.0:
            now_s = time.monotonic()
            if self._armed_s is None or now_s - self._armed_s >= 0.25 * self.after_s:
                faulthandler.dump_traceback_later(self.after_s)
                self._armed_s = now_s

    def stop(self) -> None:
        """Disarm (the node is going away)."""
        faulthandler.cancel_dump_traceback_later()
        self._armed_s = None


def topic_publishers(node, topic: str) -> list[Publisher]:
    """``(node name, endpoint gid)`` of every publisher of ``topic`` now, as the graph has it.

    What :class:`~airgait_common.commanders.Commanders` takes, in hw_bridge and sim_plant.
    """
    return [
        (f'{i.node_namespace.rstrip("/")}/{i.node_name}', bytes(i.endpoint_gid))
        for i in node.get_publishers_info_by_topic(topic)
    ]


def sample_time(stamp, ros_now_ns: int, steady_now_s: float) -> SampleTime:
    """When a message stamped ``stamp`` was stamped: on the steady clock, and as sent.

    A pressure command carries the stamp of the joint_states sample it was computed from,
    which the node checking it published on its own ROS clock; the command guard runs on
    the steady clock.  Going through the age (``ros_now_ns`` - stamp) keeps a step of the
    system clock out of the guard's timeline: only a message in flight across the step
    gets a wrong age.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time
        The message's header stamp (ROS time).
    ros_now_ns : int
        The node's ROS clock now, ns.
    steady_now_s : float
        The steady clock now, s.
    """
    stamp_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
    return SampleTime(steady_now_s - (ros_now_ns - stamp_ns) * 1e-9, stamp_ns / 1e9)
