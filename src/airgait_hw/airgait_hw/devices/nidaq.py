"""``nidaqmx`` back-end: NI hardware as the paper's lab used, through the nidaqmx Python API.

Two analog inputs read the potentiometers (single samples on demand, referenced single
ended by default) and six analog outputs (0-10 V) command the regulators.  Six AO
channels usually span more than one device or module (e.g. a cDAQ with two NI 9263),
so every channel is named in full (``cDAQ1Mod1/ao0``).

An NI analog output holds its last value when the host process dies, so open also arms
the device's hardware watchdog (``nidaqmx.system.WatchdogTask``): every AO channel goes to
0 V when no write arrived for ``watchdog_s``; each write resets the timer.  A device
without a watchdog timer is refused unless ``require_watchdog`` is False (then only the
bridge vents: a killed host leaves the muscles pressurized).

This module imports ``nidaqmx`` only in :meth:`NidaqmxDevice.open`, i.e. only when
``device: nidaqmx`` is selected; without the package, without the NI-DAQmx driver or
without the named devices, open raises DeviceError saying which of the three is missing.
"""

from .base import Device, DeviceError

TERMINALS = ('rse', 'nrse', 'diff', 'default')


def _split(channels):
    if isinstance(channels, str):
        channels = channels.split(',')
    return tuple(c.strip() for c in channels if c.strip())


class NidaqmxDevice(Device):
    """Two AI channels in, six AO channels out, on NI-DAQmx.

    Parameters
    ----------
    ai_channels : str or sequence of str
        Hip and knee potentiometer channels, e.g. ``'Dev1/ai0,Dev1/ai1'``.
    ao_channels : str or sequence of str
        Six regulator channels in conventions.MUSCLES order.
    ai_terminal : str
        Input terminal configuration: ``rse``, ``nrse``, ``diff`` or ``default``.
    ai_range_v : tuple of 2 float
        Input range, V (the potentiometer supply).
    ao_range_v : tuple of 2 float
        Output range, V (the regulators' command range).
    watchdog_s : float
        Hardware watchdog timeout, s: the AO channels go to 0 V without a write this long.
    require_watchdog : bool
        Refuse a device whose watchdog timer cannot be armed.
    """

    def __init__(self, ai_channels='Dev1/ai0,Dev1/ai1',
                 ao_channels='Dev1/ao0,Dev1/ao1,Dev1/ao2,Dev1/ao3,Dev1/ao4,Dev1/ao5',
                 ai_terminal='rse', ai_range_v=(0.0, 5.0), ao_range_v=(0.0, 10.0),
                 watchdog_s=0.1, require_watchdog=True):
        self.ai_channels = _split(ai_channels)
        self.ao_channels = _split(ao_channels)
        if len(self.ai_channels) != 2:
            raise ValueError(f'nidaqmx_ai_channels: expected 2 channels (hip, knee), got '
                             f'{len(self.ai_channels)}: {",".join(self.ai_channels)!r}')
        if len(self.ao_channels) != 6:
            raise ValueError(f'nidaqmx_ao_channels: expected 6 channels, got '
                             f'{len(self.ao_channels)}: {",".join(self.ao_channels)!r}')
        if ai_terminal not in TERMINALS:
            raise ValueError(f'nidaqmx_ai_terminal: expected one of {", ".join(TERMINALS)}, '
                             f'got {ai_terminal!r}')
        self.ai_terminal = ai_terminal
        self.ai_range_v = tuple(float(v) for v in ai_range_v)
        self.ao_range_v = tuple(float(v) for v in ao_range_v)
        self.max_output_v = self.ao_range_v[1]
        self.watchdog_s = float(watchdog_s)
        self.require_watchdog = bool(require_watchdog)
        if not 0.0 < self.watchdog_s <= 0.25:
            raise ValueError(f'nidaqmx_watchdog_s: expected 0 < s <= 0.25, got {watchdog_s!r}')
        self.hardware_watchdog = False
        self._watchdogs = []
        self._expirations = 0
        self.description = (f'nidaqmx AI {",".join(self.ai_channels)} / AO '
                            f'{",".join(self.ao_channels)}')
        self._ai = None
        self._ao = None
        self._errors = None

    def open(self):
        """Check package, driver and devices, then create the AI and AO tasks."""
        try:
            import nidaqmx
            import nidaqmx.constants
            import nidaqmx.errors
            import nidaqmx.system
        except ImportError as exc:
            raise DeviceError('device nidaqmx: the nidaqmx Python package is not installed '
                              '(pip install nidaqmx; the NI-DAQmx driver is needed too)') from exc
        self._errors = nidaqmx.errors
        try:
            present = sorted(d.name for d in nidaqmx.system.System.local().devices)
        except nidaqmx.errors.DaqNotFoundError as exc:
            raise DeviceError('device nidaqmx: the NI-DAQmx driver is not installed on this '
                              'machine (install NI-DAQmx from NI, then check the device in '
                              'NI MAX)') from exc
        except nidaqmx.errors.Error as exc:
            raise DeviceError(f'device nidaqmx: cannot list NI devices ({exc})') from exc
        wanted = sorted({c.split('/')[0] for c in self.ai_channels + self.ao_channels})
        missing = [name for name in wanted if name not in present]
        if missing:
            raise DeviceError(f'device nidaqmx: no NI device {", ".join(missing)} (present: '
                              f'{", ".join(present) or "none"}); check the channel names '
                              'and NI MAX')
        terminal = {
            'rse': nidaqmx.constants.TerminalConfiguration.RSE,
            'nrse': nidaqmx.constants.TerminalConfiguration.NRSE,
            'diff': nidaqmx.constants.TerminalConfiguration.DIFF,
            'default': nidaqmx.constants.TerminalConfiguration.DEFAULT,
        }[self.ai_terminal]
        try:
            self._ai = nidaqmx.Task('airgait_pots')
            for channel in self.ai_channels:
                self._ai.ai_channels.add_ai_voltage_chan(
                    channel, terminal_config=terminal, min_val=self.ai_range_v[0],
                    max_val=self.ai_range_v[1])
            self._ao = nidaqmx.Task('airgait_regulators')
            for channel in self.ao_channels:
                self._ao.ao_channels.add_ao_voltage_chan(
                    channel, min_val=self.ao_range_v[0], max_val=self.ao_range_v[1])
            self._ai.start()
            self._ao.start()
        except nidaqmx.errors.Error as exc:
            self.close()
            raise DeviceError(f'device nidaqmx: cannot set up the channels ({exc})') from exc
        self._arm_watchdogs()

    def _arm_watchdogs(self):
        import nidaqmx.constants
        import nidaqmx.errors
        import nidaqmx.system.watchdog
        import nidaqmx.types
        by_device = {}
        for channel in self.ao_channels:
            by_device.setdefault(channel.split('/')[0], []).append(channel)
        try:
            for device, channels in by_device.items():
                dog = nidaqmx.system.watchdog.WatchdogTask(
                    device, task_name=f'airgait_watchdog_{device}', timeout=self.watchdog_s)
                self._watchdogs.append(dog)
                dog.cfg_watchdog_ao_expir_states([
                    nidaqmx.types.AOExpirationState(
                        physical_channel=c, expiration_state=0.0,
                        output_type=nidaqmx.constants.WatchdogAOExpirState.VOLTAGE)
                    for c in channels])
                dog.start()
            self.hardware_watchdog = True
        except nidaqmx.errors.Error as exc:
            self._close_watchdogs()
            if self.require_watchdog:
                self.close()
                raise DeviceError(
                    f'device nidaqmx: cannot arm the hardware watchdog ({exc}); without it a '
                    'host that dies leaves the outputs pressurized. Use a device with a '
                    'watchdog timer, or set nidaqmx_require_watchdog false (bench only)'
                ) from exc

    def read_joint_volts(self):
        """One on-demand sample of both AI channels."""
        if self._ai is None:
            raise DeviceError('device nidaqmx: not open')
        try:
            hip_v, knee_v = self._ai.read()
        except self._errors.Error as exc:
            raise DeviceError(f'device nidaqmx: read failed ({exc})') from exc
        return float(hip_v), float(knee_v)

    def write_outputs(self, outputs_v):
        """Write all six AO channels at once."""
        if self._ao is None:
            raise DeviceError('device nidaqmx: not open')
        values = [float(v) for v in outputs_v]
        lo, hi = self.ao_range_v
        if len(values) != 6 or not all(lo <= v <= hi for v in values):
            raise DeviceError(f'device nidaqmx: refusing outputs {values!r} outside '
                              f'{lo:g}..{hi:g} V')
        try:
            self._ao.write(values)
            for dog in self._watchdogs:
                dog.reset_timer()
        except self._errors.Error as exc:
            # Includes a watchdog that expired since the last watchdog_expired() check.
            raise DeviceError(f'device nidaqmx: write failed ({exc})') from exc
        return True

    def watchdog_expired(self):
        """True if a hardware watchdog expired (outputs at 0 V); clears it so writes work."""
        expired = False
        try:
            for dog in self._watchdogs:
                if dog.expired:
                    dog.clear_expiration()
                    expired = True
        except self._errors.Error as exc:
            raise DeviceError(f'device nidaqmx: watchdog check failed ({exc})') from exc
        if expired:
            self._expirations += 1
        return expired

    def stats(self):
        """Whether the hardware watchdog is armed, and how often it expired."""
        return {'hardware_watchdog': self.hardware_watchdog,
                'watchdog_s': self.watchdog_s, 'watchdog_expirations': self._expirations}

    def _close_watchdogs(self):
        dogs, self._watchdogs = self._watchdogs, []
        self.hardware_watchdog = False
        for dog in dogs:
            try:
                dog.close()
            except Exception:  # noqa: BLE001 - a task on a vanished device may not close
                pass

    def close(self):
        """Close the tasks (NI keeps an AO at its last value: the bridge vents first)."""
        self._close_watchdogs()
        for name in ('_ai', '_ao'):
            task = getattr(self, name)
            setattr(self, name, None)
            if task is not None:
                try:
                    task.close()
                except Exception:  # noqa: BLE001 - a task on a vanished device may not close
                    pass
