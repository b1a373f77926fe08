"""``nidaqmx`` back-end: NI hardware as the paper's lab used, through the nidaqmx Python API.

Two analog inputs read the potentiometers (referenced single ended by default) and six
analog outputs (0-10 V) command the regulators.  Six AO channels usually span more than one
device or module (e.g. a cDAQ chassis with two NI 9263), so every channel is named in full
(``cDAQ1Mod1/ao0``).

An NI analog output holds its last value when the host process dies, so this back-end
relies on NI's hardware watchdog timer (``nidaqmx.system.WatchdogTask``), by NI's rules:

* The watchdog timer lives on the chassis for C Series modules (``cDAQ1``, found through
  ``Device.compact_daq_chassis_device``) and on the board itself otherwise; one watchdog
  task per chassis or board, with every AO channel it hosts set to expire to 0 V.
* The watchdog task is reserved before any other task on the device (NI refuses a watchdog
  reserved after other tasks, -201477), and started only while no other task runs: arming
  stops the AI/AO tasks, starts the watchdog, and starts them again.
* Armed on :meth:`arm` (hw_bridge's activate), disarmed on :meth:`disarm` (deactivate): an
  inactive bridge does not write, so an armed watchdog would expire and lock the outputs.
* The timer is reset every ``kick_s`` (default a fifth of the timeout) from the write
  path, not every cycle: outputs go to 0 V between ``watchdog_s - kick_s`` and
  ``watchdog_s`` after the last write.
* An expiry locks the outputs at 0 V and fails every write (-200678).  It is reported once
  by :meth:`watchdog_expired` (the bridge latches its e-stop) and cleared before the next
  vent; where clearing does not unlock the device (cDAQ-9185/9189 need a device reset), the
  chassis is reset and every task made again, and the reason is logged and counted.
* What was armed is read back (timeout, expiration state and output type of every channel,
  not expired) and checked; a simulated device is refused when a watchdog is required (its
  watchdog vents nothing).

Every read and write has an explicit short timeout (``io_timeout_s``); a timeout, like any
DAQmx error, is a DeviceError (hw_bridge latches its e-stop and vents).  Only a sample
clock missed in hardware-timed single point (-209800..-209803) is a lost sample or an
unconfirmed write, and three in a row a DeviceError.  Reads and writes go
through ``AnalogMultiChannelReader.read_one_sample`` and
``AnalogMultiChannelWriter.write_one_sample`` on preallocated buffers (one driver call
each).  Where every AI (AO) device lists hardware-timed single point in
``Device.ai_samp_modes`` (``ao_samp_modes``), that task runs on its sample clock at
``rate_hz`` (the read returns the sample of the latest clock, the write is output at the
next); elsewhere it is software timed, on demand.

This module imports ``nidaqmx`` only in :meth:`NidaqmxDevice.open`, i.e. only when
``device: nidaqmx`` is selected; without the package, without the NI-DAQmx driver or
without the named devices, open raises DeviceError saying which of the three is missing.
"""

import logging
import time

from .base import Device, DeviceError

TERMINALS = ('rse', 'nrse', 'diff', 'default')
# DAQmx status codes this back-end acts on (nidaqmx.error_codes.DAQmxErrors).
WRITE_FAILED_BECAUSE_WATCHDOG_EXPIRED = -200678
CHASSIS_WATCHDOG_TIMER_EXPIRED = -201478
CANT_RESET_EXPIRED_WATCHDOG = -200644
CANT_RESERVE_WATCHDOG_WHILE_OTHER_TASKS_RESERVED = -201477
EXPIRED_CODES = (
    WRITE_FAILED_BECAUSE_WATCHDOG_EXPIRED,
    CHASSIS_WATCHDOG_TIMER_EXPIRED,
    CANT_RESET_EXPIRED_WATCHDOG,
)
TIMEOUT_CODES = (-200284, -200474, -200560)  # samples not yet available, timed out, not done
# Hardware-timed single point: a read or write that missed its sample clock (a host late by
# a period).  Like a lost serial exchange: a lost sample or an unconfirmed write, and
# MAX_LATE_IN_ROW of them in a row a DeviceError.
LATE_CODES = (-209800, -209801, -209802, -209803)
MAX_LATE_IN_ROW = 3
# What the read-back of the armed watchdog may differ by (the driver coerces the timeout).
WATCHDOG_TIMEOUT_TOLERANCE_S = 0.001

_log = logging.getLogger(__name__)


def _split(channels):
    if isinstance(channels, str):
        channels = channels.split(',')
    return tuple(c.strip() for c in channels if c.strip())


def _device_of(channel):
    return channel.split('/')[0]


class NidaqmxDevice(Device):
    """Two AI channels in, six AO channels out, on NI-DAQmx, with NI's hardware watchdog.

    Parameters
    ----------
    ai_channels : str or sequence of str
        Hip and knee potentiometer channels, e.g. ``'cDAQ1Mod1/ai0,cDAQ1Mod1/ai1'``.
    ao_channels : str or sequence of str
        Six regulator channels in conventions.MUSCLES order.
    ai_terminal : str
        Input terminal configuration: ``rse``, ``nrse``, ``diff`` or ``default``.
    ai_range_v : tuple of 2 float
        Input range, V (the potentiometer supply).
    ao_range_v : tuple of 2 float
        Output range, V (the regulators' command range).
    watchdog_s : float
        Hardware watchdog timeout, s: the AO channels go to 0 V without a timer reset.
    require_watchdog : bool
        Refuse a device whose watchdog cannot be armed, or a simulated device.
    rate_hz : float
        Sample clock of hardware-timed single point I/O, Hz (the bridge's loop rate).
    io_timeout_s : float
        Longest wait for one read or write, s; longer is a DeviceError.
    kick_s : float or None
        Interval of the watchdog timer resets, s (default ``watchdog_s / 5``).
    """

    def __init__(
        self,
        ai_channels='cDAQ1Mod1/ai0,cDAQ1Mod1/ai1',
        ao_channels=(
            'cDAQ1Mod2/ao0,cDAQ1Mod2/ao1,cDAQ1Mod2/ao2,cDAQ1Mod2/ao3,cDAQ1Mod3/ao0,cDAQ1Mod3/ao1'
        ),
        ai_terminal='rse',
        ai_range_v=(0.0, 5.0),
        ao_range_v=(0.0, 10.0),
        watchdog_s=0.1,
        require_watchdog=True,
        rate_hz=500.0,
        io_timeout_s=0.01,
        kick_s=None,
    ):
        self.ai_channels = _split(ai_channels)
        self.ao_channels = _split(ao_channels)
        if len(self.ai_channels) != 2:
            raise ValueError(
                f'nidaqmx_ai_channels: expected 2 channels (hip, knee), got '
                f'{len(self.ai_channels)}: {",".join(self.ai_channels)!r}'
            )
        if len(self.ao_channels) != 6:
            raise ValueError(
                f'nidaqmx_ao_channels: expected 6 channels, got '
                f'{len(self.ao_channels)}: {",".join(self.ao_channels)!r}'
            )
        if ai_terminal not in TERMINALS:
            raise ValueError(
                f'nidaqmx_ai_terminal: expected one of {", ".join(TERMINALS)}, got {ai_terminal!r}'
            )
        self.ai_terminal = ai_terminal
        self.ai_range_v = tuple(float(v) for v in ai_range_v)
        self.ao_range_v = tuple(float(v) for v in ao_range_v)
        self.max_output_v = self.ao_range_v[1]
        self.watchdog_s = float(watchdog_s)
        self.require_watchdog = bool(require_watchdog)
        self.rate_hz = float(rate_hz)
        self.io_timeout_s = float(io_timeout_s)
        self.kick_s = self.watchdog_s / 5.0 if kick_s is None else float(kick_s)
        if not 0.0 < self.watchdog_s <= 0.25:
            raise ValueError(f'nidaqmx_watchdog_s: expected 0 < s <= 0.25, got {watchdog_s!r}')
        if not 0.0 < self.kick_s <= self.watchdog_s / 2.0:
            raise ValueError(
                f'watchdog kick interval {self.kick_s!r} s: expected 0 < s <= '
                'half the watchdog timeout'
            )
        if not 0.0 < self.io_timeout_s <= 0.1:
            raise ValueError(f'nidaqmx io timeout: expected 0 < s <= 0.1, got {io_timeout_s!r}')
        if not self.rate_hz > 0.0:
            raise ValueError(f'nidaqmx rate: expected > 0 Hz, got {rate_hz!r}')
        self.description = (
            f'nidaqmx AI {",".join(self.ai_channels)} / AO {",".join(self.ao_channels)}'
        )
        self.hardware_watchdog = False
        self.timing = {'ai': None, 'ao': None}
        self.armed = False
        self._nidaqmx = None
        self._dogs = []  # (host device name, WatchdogTask, its AO channels)
        self._ai = self._ao = None
        self._reader = self._writer = None
        self._ai_buf = self._ao_buf = None
        self._last_kick = 0.0
        self._expired_pending = False
        self._counts = {
            'watchdog_expirations': 0,
            'watchdog_kicks': 0,
            'device_resets': 0,
            'late_samples': 0,
        }
        self._late_in_row = 0
        self.last_recovery = ''

    # -- open: package, driver, devices, then the tasks in NI's order -----------------------

    def open(self):
        """Check package, driver and devices; reserve the watchdog, then the AI/AO tasks."""
        try:
            import nidaqmx
            import nidaqmx.constants
            import nidaqmx.errors
            import nidaqmx.stream_readers
            import nidaqmx.stream_writers
            import nidaqmx.system
            import nidaqmx.system.watchdog
            import nidaqmx.types
        except ImportError as exc:
            raise DeviceError(
                'device nidaqmx: the nidaqmx Python package is not installed '
                '(pip install nidaqmx; the NI-DAQmx driver is needed too)'
            ) from exc
        import numpy

        self._nidaqmx = nidaqmx
        self._numpy = numpy
        self.close()
        try:
            present = sorted(d.name for d in nidaqmx.system.System.local().devices)
        except nidaqmx.errors.DaqNotFoundError as exc:
            raise DeviceError(
                'device nidaqmx: the NI-DAQmx driver is not installed on this '
                'machine (install NI-DAQmx from NI, then check the device in '
                'NI MAX)'
            ) from exc
        except nidaqmx.errors.Error as exc:
            raise DeviceError(f'device nidaqmx: cannot list NI devices ({exc})') from exc
        wanted = sorted({_device_of(c) for c in self.ai_channels + self.ao_channels})
        missing = [name for name in wanted if name not in present]
        if missing:
            raise DeviceError(
                f'device nidaqmx: no NI device {", ".join(missing)} (present: '
                f'{", ".join(present) or "none"}); check the channel names '
                'and NI MAX'
            )
        try:
            self._open_tasks(wanted)
        except nidaqmx.errors.DaqError as exc:
            self.close()
            raise DeviceError(f'device nidaqmx: cannot set up the tasks ({exc})') from exc
        except DeviceError:
            self.close()
            raise

    def _open_tasks(self, wanted):
        nidaqmx = self._nidaqmx
        constants = nidaqmx.constants
        devices = {name: nidaqmx.system.Device(name) for name in wanted}
        if self.require_watchdog:
            simulated = [name for name, dev in devices.items() if dev.is_simulated]
            if simulated:
                raise DeviceError(
                    f'device nidaqmx: {", ".join(simulated)} is a simulated device: its '
                    'watchdog vents nothing. Use the hardware, or set '
                    'nidaqmx_require_watchdog false (bench only)'
                )
        self._reserve_watchdogs(devices)
        terminal = {
            'rse': constants.TerminalConfiguration.RSE,
            'nrse': constants.TerminalConfiguration.NRSE,
            'diff': constants.TerminalConfiguration.DIFF,
            'default': constants.TerminalConfiguration.DEFAULT,
        }[self.ai_terminal]
        self._ai = nidaqmx.Task('airgait_pots')
        for channel in self.ai_channels:
            self._ai.ai_channels.add_ai_voltage_chan(
                channel,
                terminal_config=terminal,
                min_val=self.ai_range_v[0],
                max_val=self.ai_range_v[1],
                units=constants.VoltageUnits.VOLTS,
            )
        self._ao = nidaqmx.Task('airgait_regulators')
        for channel in self.ao_channels:
            self._ao.ao_channels.add_ao_voltage_chan(
                channel,
                min_val=self.ao_range_v[0],
                max_val=self.ao_range_v[1],
                units=constants.VoltageUnits.VOLTS,
            )
        hwtsp = constants.AcquisitionType.HW_TIMED_SINGLE_POINT
        for name, task, channels, modes in (
            ('ai', self._ai, self.ai_channels, lambda d: d.ai_samp_modes),
            ('ao', self._ao, self.ao_channels, lambda d: d.ao_samp_modes),
        ):
            if all(hwtsp in modes(devices[_device_of(c)]) for c in channels):
                task.timing.cfg_samp_clk_timing(self.rate_hz, sample_mode=hwtsp)
                if task.timing.samp_quant_samp_mode != hwtsp:
                    raise DeviceError(
                        f'device nidaqmx: the {name} task did not take '
                        'hardware-timed single point timing'
                    )
                self.timing[name] = 'hardware-timed single point'
            else:
                self.timing[name] = 'on demand'
        for task, count in ((self._ai, 2), (self._ao, 6)):
            task.control(constants.TaskMode.TASK_COMMIT)
            if task.number_of_channels != count:
                raise DeviceError(
                    f'device nidaqmx: task {task.name} has '
                    f'{task.number_of_channels} channels, expected {count}'
                )
        self._reader = nidaqmx.stream_readers.AnalogMultiChannelReader(self._ai.in_stream)
        # The buffers are made here for the channel counts checked above: no per-call check.
        self._reader.verify_array_shape = False
        self._writer = nidaqmx.stream_writers.AnalogMultiChannelWriter(
            self._ao.out_stream, auto_start=False
        )
        self._writer.verify_array_shape = False
        self._ai_buf = self._numpy.zeros(2, dtype=self._numpy.float64)
        self._ao_buf = self._numpy.zeros(6, dtype=self._numpy.float64)
        self._start_io_tasks()

    def _reserve_watchdogs(self, devices, *, after_reset=False):
        """One watchdog task per chassis or board, reserved before any other task.

        A chassis still expired from an earlier run (a host that died) is cleared, or reset
        where clearing does not unlock it; the reason is logged.
        """
        nidaqmx = self._nidaqmx
        constants = nidaqmx.constants
        by_host = {}
        for channel in self.ao_channels:
            dev = devices[_device_of(channel)]
            if dev.product_category == constants.ProductCategory.C_SERIES_MODULE:
                host = dev.compact_daq_chassis_device.name
            else:
                host = dev.name
            by_host.setdefault(host, []).append(channel)
        try:
            for host, channels in by_host.items():
                dog = nidaqmx.system.watchdog.WatchdogTask(
                    host, task_name=f'airgait_watchdog_{host}', timeout=self.watchdog_s
                )
                self._dogs.append((host, dog, channels))
                states = dog.cfg_watchdog_ao_expir_states(
                    [
                        nidaqmx.types.AOExpirationState(
                            physical_channel=c,
                            expiration_state=0.0,
                            output_type=constants.WatchdogAOExpirState.VOLTAGE,
                        )
                        for c in channels
                    ]
                )
                dog.control(constants.TaskMode.TASK_COMMIT)
                self._check_watchdog(host, dog, zip(channels, states, strict=True))
                if dog.expired:
                    dog.clear_expiration()
                    if dog.expired:
                        if after_reset:
                            raise DeviceError(
                                f'watchdog on {host} stays expired after a device reset'
                            )
                        self._reset_hosts_and_retry(devices, host)
                        return
                    self.last_recovery = (
                        f'{host}: watchdog expired before this run (a '
                        'host that died?); expiry cleared'
                    )
                    _log.warning('nidaqmx: %s', self.last_recovery)
            self.hardware_watchdog = True
        except (nidaqmx.errors.DaqError, DeviceError) as exc:
            self._close_watchdogs()
            if self.require_watchdog:
                hint = ''
                if (
                    getattr(exc, 'error_code', None)
                    == CANT_RESERVE_WATCHDOG_WHILE_OTHER_TASKS_RESERVED
                ):
                    hint = (
                        ' Another task holds the device (a test panel in NI MAX, or '
                        'another program): close it first.'
                    )
                raise DeviceError(
                    f'device nidaqmx: cannot arm the hardware watchdog ({exc}); without it a '
                    'host that dies leaves the outputs pressurized.' + hint + ' Use a '
                    'device with an analog-output watchdog (see the airgait_hw README), or '
                    'set nidaqmx_require_watchdog false (bench only)'
                ) from exc
            _log.warning(
                'nidaqmx: no hardware watchdog (%s); a host that dies leaves the '
                'outputs where they are',
                exc,
            )

    def _check_watchdog(self, host, dog, states):
        """Read back what the driver took: timeout, 0 V voltage expiry on every channel."""
        constants = self._nidaqmx.constants
        timeout = dog.timeout
        if abs(timeout - self.watchdog_s) > WATCHDOG_TIMEOUT_TOLERANCE_S:
            raise DeviceError(
                f'watchdog on {host} reads back a {timeout:g} s timeout, '
                f'{self.watchdog_s:g} s was set'
            )
        for channel, state in states:
            kind, value = state.ao_output_type, state.ao_state
            if kind != constants.WatchdogAOExpirState.VOLTAGE or abs(value) > 1e-9:
                raise DeviceError(
                    f'watchdog on {host} reads back expiry {kind} {value!r} '
                    f'for {channel}, 0 V was set'
                )

    def _reset_hosts_and_retry(self, devices, host):
        self._close_watchdogs()
        self.last_recovery = (
            f'{host}: watchdog expired before this run and the expiry did not clear; device reset'
        )
        _log.warning('nidaqmx: %s', self.last_recovery)
        self._counts['device_resets'] += 1
        self._nidaqmx.system.Device(host).reset_device()
        self._reserve_watchdogs(devices, after_reset=True)

    def _start_io_tasks(self):
        self._ai.start()
        self._ao.start()

    # -- arm / disarm (hw_bridge's activate / deactivate) -----------------------------------

    def arm(self):
        """Start the watchdog(s): stop the AI/AO tasks, start each watchdog, start them again."""
        if self._ao is None:
            raise DeviceError('device nidaqmx: not open')
        if not self._dogs or self.armed:
            return
        errors = self._nidaqmx.errors
        try:
            if any(dog.expired for _, dog, _ in self._dogs):
                self._clear_expiry('expired while disarmed')
            self._ao.stop()
            self._ai.stop()
            for _, dog, _ in self._dogs:
                dog.start()
            self._start_io_tasks()
            for host, dog, _ in self._dogs:
                timeout = dog.timeout
                if abs(timeout - self.watchdog_s) > WATCHDOG_TIMEOUT_TOLERANCE_S or dog.expired:
                    raise DeviceError(
                        f'device nidaqmx: watchdog on {host} armed with '
                        f'{timeout:g} s (expired: {dog.expired})'
                    )
            self._kick(time.monotonic())
        except (errors.DaqError, DeviceError) as exc:
            # Leave it as it was: disarmed, the AI/AO tasks running (the vent must go out).
            for _, dog, _ in self._dogs:
                try:
                    dog.stop()
                except errors.DaqError:
                    pass
            try:
                self._start_io_tasks()
            except errors.DaqError:
                pass
            if isinstance(exc, DeviceError):
                raise
            raise DeviceError(f'device nidaqmx: cannot arm the watchdog ({exc})') from exc
        self.armed = True

    def disarm(self):
        """Stop the watchdog(s); the outputs stay where the bridge left them (vented)."""
        if not self.armed:
            return
        self.armed = False
        try:
            for _, dog, _ in self._dogs:
                dog.stop()
        except self._nidaqmx.errors.DaqError as exc:
            raise DeviceError(f'device nidaqmx: cannot disarm the watchdog ({exc})') from exc

    # -- the cycle -----------------------------------------------------------------------------

    def read_joint_volts(self):
        """One sample of both AI channels (one driver call, preallocated buffer)."""
        if self._reader is None:
            raise DeviceError('device nidaqmx: not open')
        try:
            self._reader.read_one_sample(self._ai_buf, timeout=self.io_timeout_s)
        except self._nidaqmx.errors.DaqError as exc:
            if exc.error_code in LATE_CODES:
                self._late(exc)
                return None
            raise DeviceError(self._why('read', exc)) from exc
        self._late_in_row = 0
        return float(self._ai_buf[0]), float(self._ai_buf[1])

    def _late(self, exc):
        self._counts['late_samples'] += 1
        self._late_in_row += 1
        if self._late_in_row >= MAX_LATE_IN_ROW:
            raise DeviceError(
                f'device nidaqmx: {self._late_in_row} sample clocks missed in '
                f'a row ({exc.error_code}): the host cannot keep '
                f'{self.rate_hz:g} Hz'
            ) from exc

    def write_outputs(self, outputs_v):
        """Write all six AO channels in one driver call; reset the watchdog every kick_s."""
        if self._writer is None:
            raise DeviceError('device nidaqmx: not open')
        values = [float(v) for v in outputs_v]
        lo, hi = self.ao_range_v
        if len(values) != 6 or not all(lo <= v <= hi for v in values):
            raise DeviceError(
                f'device nidaqmx: refusing outputs {values!r} outside {lo:g}..{hi:g} V'
            )
        vent = not any(values)
        self._ao_buf[:] = values
        errors = self._nidaqmx.errors
        try:
            try:
                self._writer.write_one_sample(self._ao_buf, timeout=self.io_timeout_s)
            except errors.DaqError as exc:
                if exc.error_code in LATE_CODES:
                    self._late(exc)
                    return False
                if exc.error_code not in EXPIRED_CODES:
                    raise
                # Locked at 0 V by an expiry.  Report it (the bridge latches its e-stop);
                # only a vent may be written at once, after clearing the expiry.
                self._note_expiry()
                if not vent:
                    return False
                self._clear_expiry('vent after an expiry')
                self._writer.write_one_sample(self._ao_buf, timeout=self.io_timeout_s)
            now = time.monotonic()
            if self.armed and now - self._last_kick >= self.kick_s:
                try:
                    self._kick(now)
                except errors.DaqError as exc:
                    if exc.error_code not in EXPIRED_CODES:
                        raise
                    self._note_expiry()
                    return False
        except errors.DaqError as exc:
            raise DeviceError(self._why('write', exc)) from exc
        self._late_in_row = 0
        return True

    def _kick(self, now):
        for _, dog, _ in self._dogs:
            dog.reset_timer()
        self._last_kick = now
        self._counts['watchdog_kicks'] += 1

    def _why(self, what, exc):
        if exc.error_code in TIMEOUT_CODES:
            return (
                f'device nidaqmx: {what} timed out after {self.io_timeout_s * 1e3:g} ms '
                f'({exc.error_code})'
            )
        return f'device nidaqmx: {what} failed ({exc})'

    def _note_expiry(self):
        if not self._expired_pending:
            self._counts['watchdog_expirations'] += 1
        self._expired_pending = True

    def watchdog_expired(self):
        """True once after the hardware watchdog locked the outputs at 0 V; then cleared.

        Costs no driver call unless an expiry was seen: a write fails with -200678 then.
        """
        if not self._expired_pending:
            return False
        self._expired_pending = False
        try:
            self._clear_expiry('reported to the bridge')
        except self._nidaqmx.errors.DaqError as exc:
            raise DeviceError(f'device nidaqmx: cannot clear the watchdog expiry ({exc})') from exc
        return True

    def _clear_expiry(self, why):
        """Unlock the outputs: clear the expiry, or reset the chassis where that is the way."""
        for host, dog, _ in self._dogs:
            if not dog.expired:
                continue
            try:
                dog.clear_expiration()
                still = dog.expired
            except self._nidaqmx.errors.DaqError as exc:
                still = True
                _log.warning('nidaqmx: clearing the watchdog expiry on %s failed: %s', host, exc)
            if still:
                self._reset_and_reopen(host, why)
                return

    def _reset_and_reopen(self, host, why):
        """Reset the chassis (the only way some devices leave an expiry) and rebuild."""
        self.last_recovery = (
            f'{host}: the watchdog expiry did not clear ({why}); '
            'device reset and every task made again'
        )
        _log.warning('nidaqmx: %s', self.last_recovery)
        self._counts['device_resets'] += 1
        armed = self.armed
        self._close_tasks()
        self._nidaqmx.system.Device(host).reset_device()
        wanted = sorted({_device_of(c) for c in self.ai_channels + self.ao_channels})
        self._open_tasks(wanted)
        if armed:
            self.arm()

    # -- the rest of the interface -----------------------------------------------------------

    def stats(self):
        """Watchdog state and counters, and the timing of each task."""
        out = {
            'hardware_watchdog': self.hardware_watchdog,
            'watchdog_armed': self.armed,
            'watchdog_s': self.watchdog_s,
            'watchdog_kick_s': self.kick_s,
            'ai_timing': self.timing['ai'],
            'ao_timing': self.timing['ao'],
            'watchdog_hosts': ','.join(host for host, _, _ in self._dogs),
        }
        out.update(self._counts)
        if self.last_recovery:
            out['last_recovery'] = self.last_recovery
        return out

    def _close_watchdogs(self):
        dogs, self._dogs = self._dogs, []
        self.hardware_watchdog = False
        self.armed = False
        for _, dog, _ in dogs:
            try:
                dog.close()
            except Exception:  # noqa: BLE001 - a task on a vanished device may not close
                pass

    def _close_tasks(self):
        # The AI/AO tasks first: the watchdog was reserved first and goes last.
        self._reader = self._writer = None
        for name in ('_ao', '_ai'):
            task = getattr(self, name)
            setattr(self, name, None)
            if task is not None:
                try:
                    task.close()
                except Exception:  # noqa: BLE001 - a task on a vanished device may not close
                    pass
        self._close_watchdogs()

    def close(self):
        """Close the tasks (NI keeps an AO at its last value: the bridge vents first)."""
        self._close_tasks()
        self._expired_pending = False
