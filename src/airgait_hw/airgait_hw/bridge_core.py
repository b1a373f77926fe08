"""The device side of hw_bridge: one I/O cycle and every safety decision around it (ROS-free).

:class:`BridgeCore` owns the device, the calibration, the command guard and the sensor
interlock (``airgait_common.safety``, built from the one safety configuration) and decides,
cycle by cycle, what reaches the regulators:

* a cycle reads the potentiometers (V), checks them against the ADC rails and the soft
  limits (a failed check latches the emergency stop), converts them to joint angles (rad)
  with the calibration, updates the guard and writes its set-points (Pa, as regulator
  volts); while the bridge is not active only the vent is written;
* the device's own watchdog expiring and any device error latch the emergency stop; after
  a device error nothing is written until :meth:`BridgeCore.reset_estop` reopens it;
* :class:`~airgait_common.commanders.Commanders` keeps the one-commander rule: the sole
  publisher of the pressure command claims the regulators, and while any other publishes
  every command is refused;
* :meth:`BridgeCore.diagnostics` gives the bridge's status as plain keys and values.

Time enters as ``now_s`` (monotonic seconds), so a test drives the core with a fake device
and a fake clock. Messages go to a logger with ``info``/``warning``/``error`` methods.
"""

from __future__ import annotations

import enum
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

from airgait_common.calibration import Calibration
from airgait_common.commanders import Commanders, Log
from airgait_common.errors import ConfigError
from airgait_common.safety import CommandGuard, SampleTime, SensorInterlock
from airgait_common.safety_config import SafetyConfig
from airgait_hw.devices import Device, DeviceError

# A vent whose confirmation is lost is sent again, this many times in all.
VENT_ATTEMPTS = 3
# Readings tried before a reset gives up for want of one.
RESET_READ_ATTEMPTS = 3
# Below this fraction of the nominal rate the loop counts as slow (a warning).
SLOW_LOOP_FRACTION = 0.9
# Shortest span (s) the loop rate is measured over.
RATE_WINDOW_S = 0.2
COUNTERS = ('cycles', 'missed_samples', 'unconfirmed_writes', 'overruns')


class OpenDevice(NamedTuple):
    """An open device with the calibration and sensor interlock it was opened with."""

    device: Device
    calibration: Calibration
    sensors: SensorInterlock


class Level(enum.IntEnum):
    """Diagnostic level (the values of diagnostic_msgs' DiagnosticStatus)."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass(frozen=True)
class Reading:
    """One potentiometer reading.

    Attributes
    ----------
    time_s : float
        When it was taken, monotonic s.
    volts : tuple of 2 float
        Hip and knee potentiometer voltages, V.
    angles_rad : tuple of 2 float or None
        Hip and knee angles, rad; ``None`` for a reading at an ADC rail (no angle at all).
    """

    time_s: float
    volts: tuple[float, ...]
    angles_rad: tuple[float, ...] | None


@dataclass(frozen=True)
class Diagnostics:
    """The bridge's status as plain data (what /diagnostics carries).

    Attributes
    ----------
    level : Level
        OK, WARN or ERROR.
    message : str
        One line saying why.
    hardware_id : str
        The device's description, or the back-end's name without a device.
    values : dict of str to object
        Every key and its value (shown with ``str``).
    """

    level: Level
    message: str
    hardware_id: str
    values: dict[str, object]


def format_values(values: Sequence[float] | None) -> str:
    """Numbers as one line (6 significant digits, ``nan``/``inf`` spelled out); '' for None."""
    if values is None:
        return ''
    return ' '.join(f'{v:.6g}' if math.isfinite(v) else str(v) for v in values)


class BridgeCore:
    """Device I/O under the safety rules: read, check, guard, write; vent on every failure.

    Parameters
    ----------
    safety : SafetyConfig
        The one safety configuration (pressure range, slew, watchdog, loss ramp, limits).
    rate_hz : float
        Rate the cycles run at, Hz (the guard's slew credit per update follows from it).
    log : Log
        Where the core reports e-stops, device failures and vents.

    Attributes
    ----------
    guard : CommandGuard
        The command guard every set-point comes from.
    device : Device or None
        The open device (``None`` until :meth:`open_device`, after :meth:`release`).
    calibration : Calibration or None
        Volts to angles, pressures to regulator volts.
    sensors : SensorInterlock or None
        Soft limits and the calibration's ADC rails.
    active : bool
        True while commands are forwarded; otherwise only the vent is written.
    device_failed : str or None
        Why the device failed (``None``: it works); nothing is written meanwhile.
    last_reading : Reading or None
        The last reading the cycle took.
    written : tuple of 6 float or None
        The set-points last written, Pa.
    counts : dict of str to int
        ``cycles``, ``missed_samples``, ``unconfirmed_writes``, ``overruns``.
    commanders : Commanders
        The one-commander bookkeeping.
    lock : threading.Lock
        Guards the guard and the counters (command callbacks and the I/O thread).
    device_lock : threading.RLock
        Gives the device one user at a time (I/O thread, transitions, services).
    """

    def __init__(self, safety: SafetyConfig, rate_hz: float, log: Log):
        self.safety = safety
        self.rate_hz = float(rate_hz)
        self._log = log
        self.guard: CommandGuard = safety.guard(self.rate_hz)
        self.lock = threading.Lock()
        self.device_lock = threading.RLock()
        self.device: Device | None = None
        self.calibration: Calibration | None = None
        self.sensors: SensorInterlock | None = None
        self.active = False
        self.device_failed: str | None = None
        self.last_reading: Reading | None = None
        self.written: tuple[float, ...] | None = None
        self.counts = dict.fromkeys(COUNTERS, 0)
        self.commanders = Commanders(log)
        self.loop_rate_hz: float | None = None
        self._rate_mark = (0.0, 0)

    # -- the device ----------------------------------------------------------------------

    def opened(self) -> OpenDevice:
        """The open device with its calibration and interlock; DeviceError if none is."""
        if self.device is None or self.calibration is None or self.sensors is None:
            raise DeviceError('no device is open (the bridge is not configured)')
        return OpenDevice(self.device, self.calibration, self.sensors)

    def interlock(
        self,
        calibration: Calibration,
        *,
        source: str,
        real_device: bool,
        allow_nominal: bool,
    ) -> SensorInterlock:
        """The sensor interlock of a calibration; ConfigError if it may not drive a leg.

        Parameters
        ----------
        calibration : Calibration
            The calibration to use (its ADC rails, V, enter the interlock).
        source : str
            Where it was read from (named in the error).
        real_device : bool
            True unless the back-end is the in-memory fake.
        allow_nominal : bool
            Accept a nominal calibration on a real device (a bench test without a patient).
        """
        sensors = self.safety.interlock(calibration.rail_low_v, calibration.rail_high_v)
        if calibration.nominal and real_device and not allow_nominal:
            raise ConfigError(
                f'{source} is a nominal calibration, not one recorded on this '
                'orthosis: record one (python -m '
                'airgait_hw.record_calibration) and set calibration_file, '
                'or set allow_nominal_calibration for '
                'a bench test without a patient'
            )
        return sensors

    def open_device(
        self, device: Device, calibration: Calibration, sensors: SensorInterlock
    ) -> None:
        """Open the device, check the calibration against it and the rules, and vent.

        Raises ValueError or ConfigError for a calibration that does not fit, DeviceError
        when the device cannot be opened or does not confirm the vent; the device is closed
        again then.
        """
        with self.device_lock:
            device.open()
            try:
                calibration.check_against(
                    max_pressure_pa=self.safety.max_pressure_pa,
                    safe_pressure_pa=self.safety.safe_pressure_pa,
                    soft_limits_rad=self.safety.soft_limits_rad,
                    max_output_v=device.max_output_v,
                )
                self.device, self.calibration, self.sensors = device, calibration, sensors
                self.device_failed = None
                if not self.vent('configure'):
                    raise DeviceError('the device did not confirm the vent')
            except Exception:
                self.device = None
                device.close()
                raise

    def arm(self) -> str | None:
        """Disarm the guard and arm the device's own watchdog; ``None``, or why it failed."""
        with self.lock:
            self.guard.disarm()
        try:
            with self.device_lock:
                self.opened().device.arm()
        except DeviceError as exc:
            return f'cannot arm the device watchdog: {exc}'
        return None

    def disarm(self, why: str) -> None:
        """Disarm the device's own watchdog (a failure is reported, not raised)."""
        try:
            with self.device_lock:
                self.opened().device.disarm()
        except DeviceError as exc:
            self._log.error(f'{why}: cannot disarm the device watchdog: {exc}')

    def release(self, why: str) -> None:
        """Vent and close the device (nothing to do without one)."""
        device = self.device
        if device is None:
            return
        with self.device_lock:
            vented = self.vent(why)
            device.close()
            self.device = None
        self._log.info(f'{why}: device closed, {"vented" if vented else "VENT NOT CONFIRMED"}')

    def vent(self, why: str) -> bool:
        """Write the vent set-points now; True if the device confirmed them."""
        device = self.device
        if device is None or self.calibration is None:
            return False
        vent = self.guard.vent_setpoints
        with self.device_lock:
            for _ in range(VENT_ATTEMPTS):
                try:
                    if device.write_outputs(self.calibration.outputs(vent)):
                        self.written = vent
                        # Vented and fed again: an expiry before this is history (e.g. the
                        # device's watchdog firing while the bridge was inactive).
                        device.watchdog_expired()
                        return True
                except DeviceError as exc:
                    self._log.error(
                        f'could not vent ({why}): {exc}; the DAQ vents on its own watchdog '
                        'once frames stop'
                    )
                    return False
        self._log.error(f'vent ({why}) not confirmed after {VENT_ATTEMPTS} attempts')
        return False

    def device_error(self, exc: Exception) -> None:
        """A device error: latch the e-stop, mark the device failed, try to vent."""
        with self.lock:
            first = self.device_failed is None
            self.device_failed = str(exc)
            self.guard.latch_estop(f'device error: {exc}')
        if first:
            self._log.error(
                f'device failed: {exc}; EMERGENCY STOP latched, venting '
                '(~/reset_estop once the device is back)'
            )
        self.vent('device error')

    # -- one cycle -----------------------------------------------------------------------

    def read(self) -> tuple[float, ...] | None:
        """The potentiometer voltages (V) now, ``None`` for a missed sample (DeviceError)."""
        with self.device_lock:
            return self.opened().device.read_joint_volts()

    def cycle(
        self,
        volts: Sequence[float] | None,
        now_s: float,
        on_angles: Callable[[tuple[float, ...]], object] | None = None,
    ) -> None:
        """Check a reading, update the guard to ``now_s`` and write its set-points.

        Parameters
        ----------
        volts : sequence of 2 float or None
            What :meth:`read` returned, V (``None``: a missed sample, counted).
        now_s : float
            Time of the reading, monotonic s.
        on_angles : callable, optional
            Called with the joint angles (rad) of a reading that has them, before the write.
        """
        with self.device_lock:
            try:
                if volts is None:
                    self.counts['missed_samples'] += 1
                else:
                    angles = self.take_reading(volts, now_s)
                    if angles is not None and on_angles is not None:
                        on_angles(angles)
                if self.opened().device.watchdog_expired():
                    self.latch(
                        'device watchdog expired: the link was silent for the '
                        "device's watchdog period (host stall or lost frames)"
                    )
                with self.lock:
                    setpoints = self.guard.update(now_s)
                self.drive(setpoints)
                self.counts['cycles'] += 1
            except DeviceError as exc:
                self.device_error(exc)

    def take_reading(self, volts: Sequence[float], now_s: float) -> tuple[float, ...] | None:
        """Check a reading (V), latch the e-stop if it fails; its angles (rad) or None."""
        volts = tuple(volts)
        opened = self.opened()
        rail = opened.sensors.check_volts(volts)
        angles = None if rail else tuple(opened.calibration.angles(volts))
        problem = rail or opened.sensors.check(volts, angles)
        self.last_reading = Reading(now_s, volts, angles)
        if problem:
            self.latch(problem)
        return angles

    def latch(self, reason: str) -> None:
        """Latch the emergency stop (reported once, with the first reason)."""
        with self.lock:
            first = self.guard.estop_reason is None
            self.guard.latch_estop(reason)
        if first:
            self._log.error(f'EMERGENCY STOP: {reason}; regulators vented until ~/reset_estop')

    def drive(self, setpoints_pa: Sequence[float]) -> None:
        """Write set-points (Pa); the one path to the regulators, vent-only unless active."""
        if not self.active:
            setpoints_pa = self.guard.vent_setpoints
        opened = self.opened()
        if not opened.device.write_outputs(opened.calibration.outputs(setpoints_pa)):
            self.counts['unconfirmed_writes'] += 1
        self.written = tuple(setpoints_pa)

    # -- commands and the e-stop ---------------------------------------------------------

    def command(
        self,
        pressures_pa: object,
        now_s: float,
        sample: SampleTime,
        n_publishers: int,
        state: str,
    ) -> str | None:
        """Offer a pressure command (Pa) at ``now_s``; ``None`` if taken, else why not.

        Parameters
        ----------
        pressures_pa : sequence of 6 float
            The command as it arrived (checked by the guard).
        now_s : float
            When it arrived, monotonic s.
        sample : SampleTime
            When the joint sample it was computed from was taken (its header stamp,
            :func:`airgait_common.node_helpers.sample_time`).
        n_publishers : int
            Publishers of the pressure command now (more than one: refused).
        state : str
            Lifecycle state, named when the bridge is not active.
        """
        # A second publisher makes every message suspect: refuse all of them and let the
        # guard hold, then ramp to safe.
        problem = self.commanders.refusal(n_publishers)
        with self.lock:
            if problem is not None:
                return self.guard.reject(problem)
            if self.active:
                return self.guard.accept(pressures_pa, now_s, sample)
            return self.guard.reject(f'hw_bridge is {state}, not active')

    def operator_estop(self) -> None:
        """Latch the emergency stop at the operator's request."""
        with self.lock:
            self.guard.latch_estop('operator request (~/estop)')
        self._log.error('EMERGENCY STOP: operator request; regulators vented')

    def reset_estop(self) -> tuple[bool, str]:
        """Clear a latched e-stop if the device works and the leg is within limits.

        Returns
        -------
        (bool, str)
            Whether the e-stop is clear now, and why (or why not).
        """
        with self.lock:
            reason = self.guard.estop_reason
        if reason is None:
            return True, 'no emergency stop latched'
        with self.device_lock:
            if self.device_failed is not None:
                try:
                    device = self.opened().device
                    device.close()
                    device.open()
                    if self.active:
                        device.arm()
                    if not self.vent('reset'):
                        raise DeviceError('the device did not confirm the vent')
                except DeviceError as exc:
                    return False, f'not reset: the device is still failed ({exc})'
                self.device_failed = None
            try:
                volts = None
                for _ in range(RESET_READ_ATTEMPTS):
                    volts = self.opened().device.read_joint_volts()
                    if volts is not None:
                        break
            except DeviceError as exc:
                self.device_error(exc)
                return False, f'not reset: device error ({exc})'
            if volts is None:
                return False, 'not reset: no reading from the device'
            opened = self.opened()
            problem = opened.sensors.check_volts(volts) or opened.sensors.check(
                volts, opened.calibration.angles(volts)
            )
            if problem:
                return False, f'not reset: {problem}; bring the leg within limits first'
            with self.lock:
                self.guard.reset_estop()
        self._log.warning(
            f'emergency stop reset (was: {reason}); nothing moves before a new command'
        )
        return True, f'emergency stop cleared (was: {reason}); waiting for commands'

    # -- diagnostics ---------------------------------------------------------------------

    def start_rate(self, now_s: float) -> None:
        """Start measuring the loop rate at ``now_s`` (the I/O loop starts)."""
        self._rate_mark = (now_s, self.counts['cycles'])
        self.loop_rate_hz = None

    def _measure_rate(self, now_s: float) -> None:
        t0, c0 = self._rate_mark
        cycles = self.counts['cycles']
        if not self.active:
            self.loop_rate_hz = None
        elif now_s - t0 >= RATE_WINDOW_S:
            self.loop_rate_hz = (cycles - c0) / (now_s - t0)
            self._rate_mark = (now_s, cycles)

    def diagnostics(
        self,
        now_s: float,
        *,
        state: str,
        backend: str,
        fatal_error: str | None = None,
        parameter_changes_rejected: int = 0,
    ) -> Diagnostics:
        """The bridge's status at ``now_s`` (monotonic s) as plain data.

        Parameters
        ----------
        now_s : float
            Now, monotonic s (the loop rate and the command age are measured to it).
        state : str
            Lifecycle state label.
        backend : str
            The device back-end's name.
        fatal_error : str, optional
            Why the I/O loop failed, if it did.
        parameter_changes_rejected : int
            Parameter changes refused so far.
        """
        self._measure_rate(now_s)
        with self.lock:
            g = self.guard
            estop = g.estop_reason
            vented = g.vented
            ramping = g.ramping
            last_valid = g.last_valid_s
            accepted, dropped, clamped, trips = g.accepted, g.dropped, g.clamped, g.watchdog_trips
            stale = g.stale
            last_problem = g.last_problem
        age = 'none' if last_valid is None else f'{now_s - last_valid:.3f}'
        device = self.device
        if self.device_failed is not None:
            device_state = f'failed: {self.device_failed}'
        else:
            device_state = 'open' if device is not None else 'closed'
        others = self.commanders.others
        # One figure for the message and the key (to 0.1 Hz), so the two never disagree.
        rate = None if self.loop_rate_hz is None else round(self.loop_rate_hz, 1)
        if fatal_error is not None:
            level, message = Level.ERROR, f'I/O loop failed: {fatal_error}; vented, exiting'
        elif estop is not None:
            level, message = (
                Level.ERROR,
                f'EMERGENCY STOP latched: {estop}; vented until ~/reset_estop',
            )
        elif others and state == 'active':
            level, message = (
                Level.ERROR,
                f'active, refusing commands: pressure_command has other publishers '
                f'({", ".join(others)}); commander {self.commanders.name or "(none)"}',
            )
        elif state != 'active':
            level, message = Level.OK, f'{state}: not commanding, regulators vented'
        elif ramping:
            level, message = Level.WARN, f'active, commands lost for {age} s: ramping to safe'
        elif vented:
            level, message = (
                Level.WARN,
                f'active, watchdog vented: no valid command for {age} s'
                if last_valid is not None
                else 'active, vented: waiting for commands',
            )
        elif rate is not None and rate < SLOW_LOOP_FRACTION * self.rate_hz:
            level, message = (
                Level.WARN,
                f'active, commanding, loop at {rate:.0f} of {self.rate_hz:g} Hz',
            )
        else:
            level, message = Level.OK, 'active, commanding'
        reading = self.last_reading
        values: dict[str, object] = {
            'lifecycle_state': state,
            'device': backend,
            'device_state': device_state,
            'loop_rate_hz': 'not running' if rate is None else f'{rate:.1f}',
            'nominal_rate_hz': f'{self.rate_hz:g}',
            'loop_overruns': self.counts['overruns'],
            'missed_samples': self.counts['missed_samples'],
            'unconfirmed_writes': self.counts['unconfirmed_writes'],
            # The command watchdog only runs while active; otherwise say why it is off.
            'watchdog': (
                ('ramping to safe' if ramping else 'vented' if vented else 'commanding')
                if state == 'active'
                else f'off ({state}, regulators vented)'
            ),
            'command_loss_ramp_pa_per_s': f'{g.loss_ramp:g}',
            'watchdog_timeout_s': f'{g.timeout_s:g}',
            'max_command_age_s': f'{g.max_age_s:g}',
            'last_command_age_s': age,
            'watchdog_trips': trips,
            'estop': 'latched' if estop is not None else 'clear',
            'estop_reason': estop or '',
            'commands_accepted': accepted,
            'commands_dropped': dropped,
            'commander': self.commanders.name,
            'other_publishers': ', '.join(others),
            'commands_clamped': clamped,
            'commands_stale': stale,
            'last_drop_reason': last_problem or '',
            'parameter_changes_rejected': parameter_changes_rejected,
            'setpoints_pa': format_values(self.written),
            'joint_angles_rad': format_values(reading.angles_rad if reading else None),
            'joint_volts': format_values(reading.volts if reading else None),
        }
        if device is not None:
            for key, value in device.stats().items():
                values[f'device.{key}'] = value
        return Diagnostics(
            level, message, device.description if device is not None else backend, values
        )
