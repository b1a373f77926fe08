"""hw_bridge: the managed node between the controller and the orthosis (see airgait_hw README).

Lifecycle: ``configure`` loads the calibration and opens the device (and vents it),
``activate`` starts the I/O thread (read angles, publish ``joint_states``, write guarded
set-points at ``rate_hz``), ``deactivate`` stops it and vents, ``cleanup`` closes the
device.  Commands are only forwarded while active; every interlock is in
``airgait_common.safety``.  With ``autostart`` (default) the node configures and activates
itself, which is what ``ros2 run`` and the launch files expect.
"""

import math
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
)
from airgait_common.param_spec import spec_of
from airgait_common.safety_config import load_safety_config
from airgait_hw.devices import DeviceError, make_device
from airgait_msgs.msg import MusclePressures

NODE_NAME = 'hw_bridge'
RCLError = _rclpy.RCLError
SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR
IO_SWITCH_INTERVAL_S = 0.0005
# A vent whose confirmation is lost is sent again, this many times in all.
VENT_ATTEMPTS = 3
# How often the publishers of pressure_command are looked up, s.
COMMANDER_CHECK_S = 0.05
# How long a finalized bridge keeps spinning before its process exits, s.
FINALIZED_LINGER_S = 0.5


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
        # The clock every guard decision uses; a test replaces it to replay a stream.
        self._now = time.monotonic
        self.device = None
        self.calibration = None
        self.sensors = None
        self.last_error = None
        self.fatal_error = None
        # _lock guards the CommandGuard and counters (executor and I/O thread); the device
        # lock gives the device one user at a time (I/O thread, transitions, services).
        self._lock = threading.Lock()
        self._device_lock = threading.RLock()
        self._state = 'unconfigured'
        self._active = False
        self._device_failed = None
        self._io_thread = None
        self._io_stop = threading.Event()
        self._last_reading = None
        self._written = None
        self._counts = dict.fromkeys(
            ('cycles', 'missed_samples', 'unconfirmed_writes', 'overruns'), 0
        )
        self._rate_mark = (time.monotonic(), 0)
        self._loop_rate_hz = None
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Created here, not in configure, so the topic contract is visible from the start;
        # the lifecycle publisher stays silent and commands are dropped unless active.
        self._pub = self.create_lifecycle_publisher(JointState, 'joint_states', SENSOR_QOS)
        self._cmd_sub = self.create_subscription(
            MusclePressures, 'pressure_command', self._on_command, COMMAND_QOS
        )
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_service(Trigger, '~/reset_estop', self._on_reset)
        self.create_service(Trigger, '~/estop', self._on_estop)
        # One commander (docs/safety.md, H4): the publisher of pressure_command that first
        # commanded owns the regulators; while any other publishes, nothing is driven.
        self._commander = None  # (node name, endpoint gid) of the claimed publisher
        self._others = ()  # the other publishers now on the topic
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
        # The one safety configuration; the ADC rails come with the calibration.
        try:
            self.safety = load_safety_config(safety_path)
        except ConfigError as exc:
            raise ConfigError(f'safety_config: {exc}') from None
        self.max_pressure_pa = self.safety.max_pressure_pa
        self.safe_pressure_pa = self.safety.safe_pressure_pa
        self.soft_limits_rad = self.safety.soft_limits_rad
        self.guard = self.safety.guard(self.rate_hz)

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
            sensors = self.safety.interlock(cal.rail_low_v, cal.rail_high_v)
            if cal.nominal and self.backend != 'fake' and not self.allow_nominal_calibration:
                raise ConfigError(
                    f'{path} is a nominal calibration, not one recorded on this '
                    'orthosis: record one (python -m '
                    'airgait_hw.record_calibration) and set calibration_file, '
                    'or set allow_nominal_calibration for '
                    'a bench test without a patient'
                )
            device = self._injected_device
            if device is None:
                device = make_device(self.backend, **self._device_options())
            with self._device_lock:
                device.open()
                try:
                    cal.check_against(
                        max_pressure_pa=self.max_pressure_pa,
                        safe_pressure_pa=self.safe_pressure_pa,
                        soft_limits_rad=self.soft_limits_rad,
                        max_output_v=device.max_output_v,
                    )
                    self.device, self.calibration, self.sensors = device, cal, sensors
                    self._device_failed = None
                    if not self._vent('configure'):
                        raise DeviceError('the device did not confirm the vent')
                except Exception:
                    self.device = None
                    device.close()
                    raise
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
        if self._device_failed is not None:
            self.last_error = (
                f'device failed ({self._device_failed}): reset the e-stop '
                '(~/reset_estop) or clean up and configure again'
            )
            self.get_logger().error(f'activate refused: {self.last_error}')
            return FAILURE
        result = super().on_activate(state)
        if result != SUCCESS:
            return result
        with self._lock:
            self.guard.disarm()
        if not self._arm_device():
            super().on_deactivate(state)
            return FAILURE
        if not self._vent('activate'):
            super().on_deactivate(state)
            self.last_error = 'the device did not confirm the vent'
            return FAILURE
        self._active = True
        self._start_io()
        self._state = 'active'
        self.get_logger().info(f'active: I/O at {self.rate_hz:g} Hz')
        return SUCCESS

    @_transition
    def on_deactivate(self, state):
        """Stop the I/O loop and vent; nothing is commanded until activated again."""
        self._active = False
        self._stop_io()
        self._vent('deactivate')
        self._disarm_device('deactivate')
        self._state = 'inactive'
        self.get_logger().info('inactive: regulators vented, commands dropped')
        return super().on_deactivate(state)

    @_transition
    def on_cleanup(self, state):
        """Vent and close the device."""
        self._release('cleanup')
        self._state = 'unconfigured'
        return SUCCESS

    @_transition
    def on_shutdown(self, state):
        """Stop the I/O loop, vent, close the device."""
        self._active = False
        self._stop_io()
        self._release('shutdown')
        self._state = 'finalized'
        return SUCCESS

    def on_error(self, state):
        """A transition raised: stop, vent and close, back to unconfigured."""
        self._active = False
        self._stop_io()
        self._release('error')
        self._state = 'unconfigured'
        return SUCCESS

    def shutdown_bridge(self):
        """Leave the orthosis vented and the device closed, from any state (idempotent)."""
        if self._state in ('unconfigured', 'inactive', 'active'):
            try:
                self.trigger_shutdown()
            except Exception as exc:  # noqa: BLE001 - fall through to the direct path below
                self.get_logger().error(f'shutdown transition failed: {exc}')
        self._active = False
        self._stop_io()
        self._release('shutdown')

    def destroy_node(self):
        """Vent and close before the node goes away (idempotent)."""
        if not getattr(self, '_destroyed', False):
            self._destroyed = True
            self.shutdown_bridge()
            super().destroy_node()

    def _arm_device(self):
        """Arm the device's own watchdog (activate); False, with the reason, if it failed."""
        try:
            with self._device_lock:
                self.device.arm()
        except DeviceError as exc:
            self.last_error = f'cannot arm the device watchdog: {exc}'
            self.get_logger().error(f'activate refused: {self.last_error}')
            return False
        return True

    def _disarm_device(self, why):
        try:
            with self._device_lock:
                self.device.disarm()
        except DeviceError as exc:
            self.get_logger().error(f'{why}: cannot disarm the device watchdog: {exc}')

    def _release(self, why):
        device = self.device
        if device is None:
            return
        with self._device_lock:
            vented = self._vent(why)
            device.close()
            self.device = None
        self.get_logger().info(
            f'{why}: device closed, {"vented" if vented else "VENT NOT CONFIRMED"}'
        )

    # -- the I/O loop ------------------------------------------------------------------------

    def _start_io(self):
        self._io_stop.clear()
        self._rate_mark = (time.monotonic(), self._counts['cycles'])
        self._loop_rate_hz = None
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
                    self._counts['overruns'] += 1
                    if delay < -period:
                        # Far behind (a stall): restart the schedule instead of bursting.
                        deadline = time.monotonic()
        except Exception as exc:  # noqa: BLE001 - any failure here: vent, then exit
            frame = traceback.extract_tb(exc.__traceback__)[-1]
            error = (
                f'{type(exc).__name__}: {exc} ({os.path.basename(frame.filename)}:{frame.lineno})'
            )
            self._active = False
            self.get_logger().fatal(f'I/O loop failed: {error}; venting and exiting')
            self._vent('I/O loop failure')
            # Set last: whoever sees the failure (the spin loop) finds the bridge vented.
            self.fatal_error = error

    def _cycle(self):
        """One device cycle: read, check, publish, update the guard, write."""
        if self._device_failed is not None:
            # The device is gone or faulty: nothing to talk to; the e-stop is latched and
            # the DAQ's own watchdog holds the vent. ~/reset_estop reopens it.
            self._io_stop.wait(1.0 / self.rate_hz)
            return
        with self._device_lock:
            try:
                volts = self.device.read_joint_volts()
                now = self._now()
                if volts is None:
                    self._counts['missed_samples'] += 1
                else:
                    self._on_reading(volts, now)
                if self.device.watchdog_expired():
                    self._latch(
                        'device watchdog expired: the link was silent for the '
                        "device's watchdog period (host stall or lost frames)"
                    )
                with self._lock:
                    setpoints = self.guard.update(now)
                self._drive(setpoints)
                self._counts['cycles'] += 1
            except DeviceError as exc:
                self._on_device_error(exc)

    def _on_reading(self, volts, now):
        cal = self.calibration
        rail = self.sensors.check_volts(volts)
        angles = None if rail else cal.angles(volts)
        problem = rail or self.sensors.check(volts, angles)
        self._last_reading = (now, volts, angles)
        if problem:
            self._latch(problem)
        if angles is not None:
            # A reading at a rail is no angle at all: publish nothing rather than garbage.
            msg = JointState()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.name = list(JOINTS)
            msg.position = [float(a) for a in angles]
            self._pub.publish(msg)

    def _latch(self, reason):
        with self._lock:
            first = self.guard.estop_reason is None
            self.guard.latch_estop(reason)
        if first:
            self.get_logger().error(
                f'EMERGENCY STOP: {reason}; regulators vented until ~/reset_estop'
            )

    def _drive(self, setpoints):
        """Write set-points (Pa); the one path to the regulators, vent-only unless active."""
        if not self._active:
            setpoints = self.guard.vent_setpoints
        if not self.device.write_outputs(self.calibration.outputs(setpoints)):
            self._counts['unconfirmed_writes'] += 1
        self._written = tuple(setpoints)

    def _vent(self, why):
        """Write the vent set-points now; True if the device confirmed them."""
        device = self.device
        if device is None or self.calibration is None:
            return False
        vent = self.guard.vent_setpoints
        with self._device_lock:
            for _ in range(VENT_ATTEMPTS):
                try:
                    if device.write_outputs(self.calibration.outputs(vent)):
                        self._written = vent
                        # Vented and fed again: an expiry before this is history (e.g. the
                        # device's watchdog firing while the bridge was inactive).
                        device.watchdog_expired()
                        return True
                except DeviceError as exc:
                    self.get_logger().error(
                        f'could not vent ({why}): {exc}; the DAQ vents on its own watchdog '
                        'once frames stop'
                    )
                    return False
        self.get_logger().error(f'vent ({why}) not confirmed after {VENT_ATTEMPTS} attempts')
        return False

    def _on_device_error(self, exc):
        with self._lock:
            first = self._device_failed is None
            self._device_failed = str(exc)
            self.guard.latch_estop(f'device error: {exc}')
        if first:
            self.get_logger().error(
                f'device failed: {exc}; EMERGENCY STOP latched, venting '
                '(~/reset_estop once the device is back)'
            )
        self._vent('device error')

    # -- commands and services -------------------------------------------------------------

    def _command_publishers(self):
        """``(node name, endpoint gid)`` of every publisher of ``pressure_command`` now."""
        infos = self.get_publishers_info_by_topic(self._cmd_sub.topic_name)
        return [
            (f'{i.node_namespace.rstrip("/")}/{i.node_name}', bytes(i.endpoint_gid)) for i in infos
        ]

    def _check_commanders(self):
        """Claim the sole publisher; refuse everything while a second one publishes."""
        pubs = self._command_publishers()
        claimed = self._commander
        if claimed is not None and claimed not in pubs:
            self.get_logger().warning(
                f'commander {claimed[0]} left pressure_command; the '
                'next sole publisher may claim it'
            )
            claimed = self._commander = None
        if claimed is None and len(pubs) == 1:
            claimed = self._commander = pubs[0]
            self.get_logger().info(
                f'commander: {claimed[0]} (the only publisher of pressure_command)'
            )
        others = tuple(sorted(name for name, gid in pubs if (name, gid) != claimed))
        if others != self._others:
            if others:
                self.get_logger().error(
                    f'pressure_command has other publishers ({", ".join(others)}) besides '
                    f'the commander {claimed[0] if claimed else "(none yet)"}: every command '
                    'is refused until only one publisher remains'
                )
            elif self._others:
                self.get_logger().warning(
                    'pressure_command has one publisher again: commands accepted'
                )
            self._others = others

    def _on_command(self, msg):
        now = self._now()
        problem = None
        # Messages carry no publisher id in this rclpy (MessageInfo has no publisher_gid),
        # so a second publisher makes every message suspect: refuse all of them, and let
        # the guard hold, then ramp to safe. The count is checked per message as well,
        # so a publisher the periodic check has not seen yet is caught at its first one.
        if self._others or self.count_publishers(self._cmd_sub.topic_name) > 1:
            problem = (
                f'pressure_command has {self.count_publishers(self._cmd_sub.topic_name)}'
                ' publishers: one commander only'
            )
        with self._lock:
            if problem is not None:
                problem = self.guard.reject(problem)
            elif self._active:
                problem = self.guard.accept(msg.pressure_pa, now)
            else:
                problem = self.guard.reject(f'hw_bridge is {self._state}, not active')
        if problem:
            self.get_logger().warning(f'command dropped: {problem}', throttle_duration_sec=1.0)

    def _on_estop(self, request, response):
        with self._lock:
            self.guard.latch_estop('operator request (~/estop)')
        self.get_logger().error('EMERGENCY STOP: operator request; regulators vented')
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
        with self._lock:
            reason = self.guard.estop_reason
        if reason is None:
            return True, 'no emergency stop latched'
        with self._device_lock:
            if self._device_failed is not None:
                try:
                    self.device.close()
                    self.device.open()
                    if self._active:
                        self.device.arm()
                    if not self._vent('reset'):
                        raise DeviceError('the device did not confirm the vent')
                except DeviceError as exc:
                    return False, f'not reset: the device is still failed ({exc})'
                self._device_failed = None
            try:
                volts = None
                for _ in range(3):
                    volts = self.device.read_joint_volts()
                    if volts is not None:
                        break
            except DeviceError as exc:
                self._on_device_error(exc)
                return False, f'not reset: device error ({exc})'
            if volts is None:
                return False, 'not reset: no reading from the device'
            problem = self.sensors.check_volts(volts) or self.sensors.check(
                volts, self.calibration.angles(volts)
            )
            if problem:
                return False, f'not reset: {problem}; bring the leg within limits first'
            with self._lock:
                self.guard.reset_estop()
        self.get_logger().warning(
            f'emergency stop reset (was: {reason}); nothing moves before a new command'
        )
        return True, f'emergency stop cleared (was: {reason}); waiting for commands'

    # -- diagnostics -------------------------------------------------------------------------

    def diagnostic_status(self):
        """The bridge's DiagnosticStatus now (what /diagnostics carries)."""
        now = time.monotonic()
        t0, c0 = self._rate_mark
        cycles = self._counts['cycles']
        if not self._active:
            self._loop_rate_hz = None
        elif now - t0 >= 0.2:
            self._loop_rate_hz = (cycles - c0) / (now - t0)
            self._rate_mark = (now, cycles)
        with self._lock:
            g = self.guard
            estop = g.estop_reason
            vented = g.vented
            ramping = g.ramping
            last_valid = g.last_valid_s
            counts = (g.accepted, g.dropped, g.clamped, g.watchdog_trips)
            last_problem = g.last_problem
        age = 'none' if last_valid is None else f'{now - last_valid:.3f}'
        device = self.device
        if self._device_failed is not None:
            device_state = f'failed: {self._device_failed}'
        else:
            device_state = 'open' if device is not None else 'closed'
        status = DiagnosticStatus()
        status.name = f'{self.get_fully_qualified_name()}: orthosis'
        status.hardware_id = device.description if device is not None else self.backend
        if self.fatal_error is not None:
            status.level, status.message = (
                DiagnosticStatus.ERROR,
                (f'I/O loop failed: {self.fatal_error}; vented, exiting'),
            )
        elif estop is not None:
            status.level, status.message = (
                DiagnosticStatus.ERROR,
                (f'EMERGENCY STOP latched: {estop}; vented until ~/reset_estop'),
            )
        elif self._others and self._state == 'active':
            status.level, status.message = (
                DiagnosticStatus.ERROR,
                (
                    f'active, refusing commands: pressure_command has other publishers '
                    f'({", ".join(self._others)}); commander '
                    f'{self._commander[0] if self._commander else "(none)"}'
                ),
            )
        elif self._state != 'active':
            status.level, status.message = (
                DiagnosticStatus.OK,
                (f'{self._state}: not commanding, regulators vented'),
            )
        elif ramping:
            status.level, status.message = (
                DiagnosticStatus.WARN,
                (f'active, commands lost for {age} s: ramping to safe'),
            )
        elif vented:
            status.level, status.message = (
                DiagnosticStatus.WARN,
                (
                    f'active, watchdog vented: no valid command for {age} s'
                    if last_valid is not None
                    else 'active, vented: waiting for commands'
                ),
            )
        elif self._loop_rate_hz is not None and self._loop_rate_hz < 0.9 * self.rate_hz:
            status.level, status.message = (
                DiagnosticStatus.WARN,
                (f'active, commanding, loop at {self._loop_rate_hz:.0f} of {self.rate_hz:g} Hz'),
            )
        else:
            status.level, status.message = DiagnosticStatus.OK, 'active, commanding'
        reading = self._last_reading
        values = {
            'lifecycle_state': self._state,
            'device': self.backend,
            'device_state': device_state,
            'loop_rate_hz': (
                'not running' if self._loop_rate_hz is None else f'{self._loop_rate_hz:.1f}'
            ),
            'nominal_rate_hz': f'{self.rate_hz:g}',
            'loop_overruns': self._counts['overruns'],
            'missed_samples': self._counts['missed_samples'],
            'unconfirmed_writes': self._counts['unconfirmed_writes'],
            # The command watchdog only runs while active; otherwise say why it is off.
            'watchdog': (
                ('ramping to safe' if ramping else 'vented' if vented else 'commanding')
                if self._state == 'active'
                else f'off ({self._state}, regulators vented)'
            ),
            'command_loss_ramp_pa_per_s': f'{g.loss_ramp:g}',
            'watchdog_timeout_s': f'{g.timeout_s:g}',
            'last_command_age_s': age,
            'watchdog_trips': counts[3],
            'estop': 'latched' if estop is not None else 'clear',
            'estop_reason': estop or '',
            'commands_accepted': counts[0],
            'commands_dropped': counts[1],
            'commander': self._commander[0] if self._commander else '',
            'other_publishers': ', '.join(self._others),
            'commands_clamped': counts[2],
            'last_drop_reason': last_problem or '',
            'parameter_changes_rejected': self.parameter_changes.refused,
            'setpoints_pa': _fmt(self._written),
            'joint_angles_rad': _fmt(reading[2] if reading else None),
            'joint_volts': _fmt(reading[1] if reading else None),
        }
        if device is not None:
            for key, value in device.stats().items():
                values[f'device.{key}'] = value
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        return status

    def publish_diagnostics(self):
        """Publish the bridge's status on /diagnostics."""
        publish_diagnostic(self, self._diag_pub, self.diagnostic_status())


def _fmt(values):
    if values is None:
        return ''
    return ' '.join(f'{v:.6g}' if math.isfinite(v) else str(v) for v in values)


def spin_bridge(node, executor, stop):
    """Spin until a stop is asked or the I/O loop failed; return the exit status.

    A stop is SIGINT/SIGTERM (``stop``), rclpy shutting down, or the lifecycle
    ``shutdown`` transition (``ros2 lifecycle set /hw_bridge shutdown``): once finalized,
    vented and closed, the process has nothing left to do and exits with status 0.
    """
    finalized_at = None
    while not stop.is_set() and rclpy.ok(context=executor.context) and node.fatal_error is None:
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
