"""hw_bridge: the managed node between the controller and the orthosis (see airgait_hw README).

Lifecycle: ``configure`` loads the calibration and opens the device (and vents it),
``activate`` starts the I/O thread (read angles, publish ``joint_states``, write guarded
set-points at ``rate_hz``), ``deactivate`` stops it and vents, ``cleanup`` closes the
device.  Commands are only forwarded while active; every interlock is in
``airgait_common.safety``.  With ``autostart`` (default) the node configures and activates
itself, which is what ``ros2 run`` and the launch files expect.
"""

import os
import sys
import threading
import time
import traceback

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from airgait_common.calibration import Calibration
from airgait_common.commanders import COMMANDER_CHECK_S
from airgait_common.config_files import resolve_config
from airgait_common.conventions import JOINTS
from airgait_common.errors import ConfigError
from airgait_common.node_helpers import (
    COMMAND_QOS,
    SENSOR_QOS,
    ParameterChangeCount,
    ParameterSet,
    StartupError,
    publish_diagnostic,
    run_node,
    sample_time,
    topic_publishers,
)
from airgait_common.param_spec import spec_of
from airgait_common.safety_config import load_safety_config
from airgait_hw.bridge_core import BridgeCore, Level
from airgait_hw.devices import DeviceError, make_device
from airgait_msgs.msg import MusclePressures

NODE_NAME = 'hw_bridge'
RCLError = _rclpy.RCLError
SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR
IO_SWITCH_INTERVAL_S = 0.0005
# How long a finalized bridge keeps spinning before its process exits, s.
FINALIZED_LINGER_S = 0.5
_LEVELS = {
    Level.OK: DiagnosticStatus.OK,
    Level.WARN: DiagnosticStatus.WARN,
    Level.ERROR: DiagnosticStatus.ERROR,
}


def _transition(method):
    """Log what a transition callback raised (rclpy would turn it into a silent ERROR)."""

    def wrapper(self, state):
        try:
            return method(self, state)
        except Exception as exc:  # noqa: BLE001 - reported, then rclpy runs on_error
            self.last_error = f'{type(exc).__name__}: {exc}'
            self.get_logger().error(f'{method.__name__} failed: {self.last_error}')
            return ERROR

    wrapper.__name__ = method.__name__
    wrapper.__doc__ = method.__doc__
    return wrapper


class HwBridgeNode(LifecycleNode):
    """Managed device I/O: angles out, guarded pressures in, vented on every failure."""

    def __init__(self, *, node_name=NODE_NAME, namespace=None, device=None, **kwargs):
        super().__init__(node_name, namespace=namespace, **kwargs)
        try:
            self._declare()
        except (
            InvalidParameterValueException,
            InvalidParameterTypeException,
            ValueError,
            ConfigError,
        ) as exc:
            super().destroy_node()
            raise StartupError(node_name, str(exc)) from exc
        self.parameter_changes = ParameterChangeCount(self)
        self._guard_change_state_service()
        self._injected_device = device
        # The clocks every guard decision uses (steady s; ROS ns for the stamps of
        # joint_states and so of the commands); a test replaces them to replay a stream.
        self._now = time.monotonic
        self._ros_now_ns = self._ros_clock_ns
        self.last_error = None
        self.fatal_error = None
        self._state = 'unconfigured'
        self._io_thread = None
        self._io_stop = threading.Event()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Created here, not in configure, so the topic contract is visible from the start;
        # the lifecycle publisher stays silent and commands are dropped unless active.
        self._pub = self.create_lifecycle_publisher(JointState, 'joint_states', SENSOR_QOS)
        self._cmd_sub = self.create_subscription(
            MusclePressures, 'pressure_command', self._on_command, COMMAND_QOS
        )
        # Resolved once: it is looked up at every command (one commander).
        self._cmd_topic = self._cmd_sub.topic_name
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_service(Trigger, '~/reset_estop', self._on_reset)
        self.create_service(Trigger, '~/estop', self._on_estop)
        # One commander (docs/safety.md, H4): the publisher of pressure_command that first
        # commanded owns the regulators; while any other publishes, nothing is driven.
        self.create_timer(COMMANDER_CHECK_S, self._check_commanders, clock=self._steady)
        self.create_timer(
            1.0 / self.diagnostics_rate_hz, self.publish_diagnostics, clock=self._steady
        )

    def _guard_change_state_service(self):
        # rclpy's change_state service raises RCLError out of the executor for a transition
        # that does not exist from the current state (e.g. activate while unconfigured):
        # an operator's mistake would end the spin loop. Answer it with success=False.
        service = getattr(self, '_service_change_state', None)
        if service is None:
            return
        handler = service.callback

        def change_state(request, response):
            try:
                return handler(request, response)
            except RCLError as exc:
                self.get_logger().warning(
                    f'refused transition {request.transition.id} '
                    f'{request.transition.label!r} from {self._state}: {exc}'
                )
                response.success = False
                return response

        service.callback = change_state

    def _declare(self):
        ps = self.params = ParameterSet(self)
        v = ps.declare_spec(spec_of(NODE_NAME))
        self.autostart, self.backend, self.rate_hz = v['autostart'], v['device'], v['rate_hz']
        safety_path, self.calibration_file = v['safety_config'], v['calibration_file']
        self.allow_nominal_calibration = v['allow_nominal_calibration']
        self.diagnostics_rate_hz = v['diagnostics_rate_hz']
        self.joint_states_decimation = v['joint_states_decimation']
        # Readings checked and joint_states published so far (the I/O thread counts).
        self.readings = 0
        self.joint_states_published = 0
        # The one safety configuration; the ADC rails come with the calibration.
        try:
            self.safety = load_safety_config(safety_path)
        except ConfigError as exc:
            raise ConfigError(f'safety_config: {exc}') from None
        self.max_pressure_pa = self.safety.max_pressure_pa
        self.safe_pressure_pa = self.safety.safe_pressure_pa
        self.soft_limits_rad = self.safety.soft_limits_rad
        # The device, the guard and every decision of an I/O cycle (ROS-free).
        self.core = BridgeCore(self.safety, self.rate_hz, self.get_logger())

    @property
    def guard(self):
        """The command guard every set-point comes from (``airgait_common.safety``)."""
        return self.core.guard

    @property
    def device(self):
        """The open device, ``None`` when unconfigured."""
        return self.core.device

    @property
    def calibration(self):
        """The calibration in use, ``None`` until configured."""
        return self.core.calibration

    def _device_options(self):
        v = self.params.values
        if self.backend == 'serial':
            return {
                'port': v['serial_port'],
                'baudrate': v['serial_baud'],
                'timeout_s': v['serial_timeout_s'],
                'max_errors': v['serial_max_errors'],
            }
        if self.backend == 'nidaqmx':
            return {
                'ai_channels': v['nidaqmx_ai_channels'],
                'ao_channels': v['nidaqmx_ao_channels'],
                'ai_terminal': v['nidaqmx_ai_terminal'],
                'watchdog_s': v['nidaqmx_watchdog_s'],
                'require_watchdog': v['nidaqmx_require_watchdog'],
                'rate_hz': self.rate_hz,
            }
        return {}

    # -- lifecycle -------------------------------------------------------------------------

    @property
    def state(self):
        """Lifecycle state label: unconfigured, inactive, active or finalized."""
        return self._state

    def start(self):
        """Configure then activate (``autostart``); raise StartupError saying why not."""
        if self.trigger_configure() != SUCCESS:
            raise StartupError(self.get_name(), f'configure failed: {self.last_error}')
        if self.trigger_activate() != SUCCESS:
            raise StartupError(self.get_name(), f'activate failed: {self.last_error}')

    @_transition
    def on_configure(self, state):
        """Load the calibration, open the device, vent it."""
        try:
            path = resolve_config(self.calibration_file, 'hw_calibration.yaml')
            cal = Calibration.load(path)
            sensors = self.core.interlock(
                cal,
                source=path,
                real_device=self.backend != 'fake',
                allow_nominal=self.allow_nominal_calibration,
            )
            device = self._injected_device
            if device is None:
                device = make_device(self.backend, **self._device_options())
            self.core.open_device(device, cal, sensors)
        except (ConfigError, FileNotFoundError, ValueError, DeviceError) as exc:
            self.last_error = str(exc)
            self.get_logger().error(f'configure failed: {exc}')
            return FAILURE
        self._state = 'inactive'
        self.get_logger().info(
            f'configured: {self.device.description}, calibration {cal.source}, '
            f'max {self.max_pressure_pa:g} Pa, watchdog {self.guard.timeout_s * 1e3:g} ms'
        )
        return SUCCESS

    @_transition
    def on_activate(self, state):
        """Start the I/O loop; commands are forwarded from now on."""
        if self.core.device_failed is not None:
            self.last_error = (
                f'device failed ({self.core.device_failed}): reset the e-stop '
                '(~/reset_estop) or clean up and configure again'
            )
            self.get_logger().error(f'activate refused: {self.last_error}')
            return FAILURE
        result = super().on_activate(state)
        if result != SUCCESS:
            return result
        problem = self.core.arm()
        if problem is not None:
            self.last_error = problem
            self.get_logger().error(f'activate refused: {self.last_error}')
            super().on_deactivate(state)
            return FAILURE
        if not self.core.vent('activate'):
            super().on_deactivate(state)
            self.last_error = 'the device did not confirm the vent'
            return FAILURE
        self.core.active = True
        self._start_io()
        self._state = 'active'
        self.get_logger().info(
            f'active: I/O at {self.rate_hz:g} Hz, joint_states at '
            f'{self.rate_hz / self.joint_states_decimation:g} Hz'
        )
        return SUCCESS

    @_transition
    def on_deactivate(self, state):
        """Stop the I/O loop and vent; nothing is commanded until activated again."""
        self.core.active = False
        self._stop_io()
        self.core.vent('deactivate')
        self.core.disarm('deactivate')
        self._state = 'inactive'
        self.get_logger().info('inactive: regulators vented, commands dropped')
        return super().on_deactivate(state)

    @_transition
    def on_cleanup(self, state):
        """Vent and close the device."""
        self.core.release('cleanup')
        self._state = 'unconfigured'
        return SUCCESS

    @_transition
    def on_shutdown(self, state):
        """Stop the I/O loop, vent, close the device."""
        self.core.active = False
        self._stop_io()
        self.core.release('shutdown')
        self._state = 'finalized'
        return SUCCESS

    def on_error(self, state):
        """A transition raised: stop, vent and close, back to unconfigured."""
        self.core.active = False
        self._stop_io()
        self.core.release('error')
        self._state = 'unconfigured'
        return SUCCESS

    def shutdown_bridge(self):
        """Leave the orthosis vented and the device closed, from any state (idempotent)."""
        if self._state in ('unconfigured', 'inactive', 'active'):
            try:
                self.trigger_shutdown()
            except Exception as exc:  # noqa: BLE001 - fall through to the direct path below
                self.get_logger().error(f'shutdown transition failed: {exc}')
        self.core.active = False
        self._stop_io()
        self.core.release('shutdown')

    def before_teardown(self):
        """Vent and close, still at the node's priority (run_node calls it first)."""
        self.shutdown_bridge()

    def destroy_node(self):
        """Vent and close before the node goes away (idempotent)."""
        if not getattr(self, '_destroyed', False):
            self._destroyed = True
            self.shutdown_bridge()
            super().destroy_node()

    # -- the I/O loop ------------------------------------------------------------------------

    def _start_io(self):
        self._io_stop.clear()
        self.core.start_rate(time.monotonic())
        self._io_thread = threading.Thread(target=self._io_main, name='hw_bridge_io', daemon=True)
        self._io_thread.start()

    def _stop_io(self):
        self._io_stop.set()
        thread, self._io_thread = self._io_thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)
            if thread.is_alive():
                self.get_logger().error('I/O thread did not stop within 2 s')

    def _io_main(self):
        period = 1.0 / self.rate_hz
        deadline = time.monotonic()
        try:
            while not self._io_stop.is_set():
                self._cycle()
                deadline += period
                delay = deadline - time.monotonic()
                if delay > 0.0:
                    self._io_stop.wait(delay)
                else:
                    self.core.counts['overruns'] += 1
                    if delay < -period:
                        # Far behind (a stall): restart the schedule instead of bursting.
                        deadline = time.monotonic()
        except Exception as exc:  # noqa: BLE001 - any failure here: vent, then exit
            frame = traceback.extract_tb(exc.__traceback__)[-1]
            error = (
                f'{type(exc).__name__}: {exc} ({os.path.basename(frame.filename)}:{frame.lineno})'
            )
            self.core.active = False
            self.get_logger().fatal(f'I/O loop failed: {error}; venting and exiting')
            self.core.vent('I/O loop failure')
            # Set last: whoever sees the failure (the spin loop) finds the bridge vented.
            self.fatal_error = error

    def _cycle(self):
        """One device cycle: read, check, publish, update the guard, write."""
        core = self.core
        if core.device_failed is not None:
            # The device is gone or faulty: nothing to talk to; the e-stop is latched and
            # the DAQ's own watchdog holds the vent. ~/reset_estop reopens it.
            self._io_stop.wait(1.0 / self.rate_hz)
            return
        # One user of the device from the read to the write (transitions, services).
        with core.device_lock:
            try:
                volts = core.read()
            except DeviceError as exc:
                core.device_error(exc)
                return
            core.cycle(volts, self._now(), self._publish_angles)

    def _ros_clock_ns(self):
        return self.get_clock().now().nanoseconds

    def _publish_angles(self, angles):
        self.readings += 1
        if (self.readings - 1) % self.joint_states_decimation:
            return  # every reading was checked; joint_states at the rate the control needs
        msg = JointState()
        ns = self._ros_now_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        msg.name = list(JOINTS)
        msg.position = [float(a) for a in angles]
        self._pub.publish(msg)
        self.joint_states_published += 1

    # -- commands and services -------------------------------------------------------------

    def _check_commanders(self):
        """Claim the sole publisher; refuse everything while a second one publishes."""
        self.core.commanders.update(topic_publishers(self, self._cmd_topic))

    def _on_command(self, msg):
        now = self._now()
        # Messages carry no publisher id in this rclpy (MessageInfo has no publisher_gid),
        # so the core refuses every message while a second publisher is on the topic; the
        # count is taken per message, so a publisher the periodic check has not seen yet
        # is caught at its first one.
        sample = sample_time(msg.header.stamp, self._ros_now_ns(), now)
        problem = self.core.command(
            msg.pressure_pa,
            now,
            sample,
            self.count_publishers(self._cmd_topic),
            self._state,
        )
        if problem:
            self.get_logger().warning(f'command dropped: {problem}', throttle_duration_sec=1.0)

    def _on_estop(self, request, response):
        self.core.operator_estop()
        response.success = True
        response.message = 'emergency stop latched'
        return response

    def _on_reset(self, request, response):
        response.success, response.message = self.reset_estop()
        return response

    def reset_estop(self):
        """Clear a latched e-stop if the device works and the leg is within limits."""
        if self._state not in ('inactive', 'active'):
            return False, f'hw_bridge is {self._state}: configure it first'
        return self.core.reset_estop()

    # -- diagnostics -------------------------------------------------------------------------

    def diagnostic_status(self):
        """The bridge's DiagnosticStatus now (what /diagnostics carries)."""
        d = self.core.diagnostics(
            time.monotonic(),
            state=self._state,
            backend=self.backend,
            fatal_error=self.fatal_error,
            parameter_changes_rejected=self.parameter_changes.refused,
        )
        status = DiagnosticStatus()
        status.name = f'{self.get_fully_qualified_name()}: orthosis'
        status.hardware_id = d.hardware_id
        status.level, status.message = _LEVELS[d.level], d.message
        status.values = [KeyValue(key=k, value=str(v)) for k, v in d.values.items()]
        return status

    def publish_diagnostics(self):
        """Publish the bridge's status on /diagnostics."""
        publish_diagnostic(self, self._diag_pub, self.diagnostic_status())


def spin_bridge(node, executor, stop, stepped):
    """Spin until a stop is asked or the I/O loop failed; return the exit status.

    A stop is SIGINT/SIGTERM (``stop``), rclpy shutting down, or the lifecycle
    ``shutdown`` transition (``ros2 lifecycle set /hw_bridge shutdown``): once finalized,
    vented and closed, the process has nothing left to do and exits with status 0.
    """
    finalized_at = None
    while not stop.is_set() and rclpy.ok(context=executor.context) and node.fatal_error is None:
        stepped()
        executor.spin_once(timeout_sec=0.02)
        if node.state == 'finalized':
            if finalized_at is None:
                finalized_at = time.monotonic()
                node.get_logger().info(
                    'finalized (lifecycle shutdown): vented, device closed; exiting'
                )
            # Spin on briefly so the change_state reply reaches the caller (a reply
            # written just before the process ends can be lost with its participant).
            elif time.monotonic() - finalized_at > FINALIZED_LINGER_S:
                break
    if node.fatal_error is not None:
        # Last report before exit, so a monitor sees why the bridge went away.
        node.publish_diagnostics()
        return 1
    return 0


def main(args=None):
    """Run hw_bridge until SIGINT/SIGTERM or an I/O failure; it vents before it exits."""
    # The I/O thread waits on the device with the GIL released; hand the GIL back to it
    # within 0.5 ms (Python's default is 5 ms) so the executor thread cannot delay a cycle.
    sys.setswitchinterval(IO_SWITCH_INTERVAL_S)
    return run_node(HwBridgeNode, args, prepare=_autostart, spin=spin_bridge)


def _autostart(node):
    if node.autostart:
        node.start()


if __name__ == '__main__':
    raise SystemExit(main())
