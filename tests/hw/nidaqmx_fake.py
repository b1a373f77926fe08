"""An autospec'd NI-DAQmx driver interpreter under the real nidaqmx Python layer.

nidaqmx-python's own unit tests replace the interpreter that ``nidaqmx.utils.
_select_interpreter`` returns (the ctypes ``LibraryInterpreter`` over libnidaqmx, or the
gRPC one) with a mock of ``BaseInterpreter``; everything above it (Task, WatchdogTask,
Device, the stream readers and writers) is nidaqmx's real code.  ``FakeDaqmx`` does the
same with ``unittest.mock.create_autospec(BaseInterpreter, instance=True)`` (so a call with
a wrong signature fails as it would against the driver), records every call in order, and
answers them as a small model of NI's hardware rules does:

* the devices present, their product category, chassis, simulation flag and sample modes;
* a watchdog task must be reserved before any other task on its chassis (-201477), and
  may not start while another task there runs (-201477 too);
* an armed watchdog that is not reset for its timeout expires (``expire()`` makes it so);
  then every AO write on that chassis fails (-200678) until the expiry is cleared, or,
  with ``clear_needs_reset`` (cDAQ-9185/9189), until the chassis is reset;
* ``errors`` injects a DAQmx error into the next call of a named method.

An unexpected attribute read raises, so a test notices when the back-end asks for
something the model does not know.
"""

import collections
import contextlib
from unittest import mock

import numpy

MODULE = 14659  # ProductCategory.C_SERIES_MODULE
CHASSIS = 14658  # ProductCategory.COMPACT_DAQ_CHASSIS
X_SERIES = 15858  # ProductCategory.X_SERIES_DAQ
HWTSP = 12522  # AcquisitionType.HW_TIMED_SINGLE_POINT
FINITE, CONTINUOUS = 10178, 10123
VOLTAGE_EXPIRY = 10322  # WatchdogAOExpirState.VOLTAGE
RESET_TIMER, CLEAR_EXPIRATION = 0, 1  # WDTTaskAction

# A cDAQ-9185 with an NI 9201 (AI) and two NI 9263 (AO): hardware-timed single point on all.
CDAQ = {
    'cDAQ1': {'category': CHASSIS, 'chassis': '', 'simulated': False, 'ai': [], 'ao': []},
    'cDAQ1Mod1': {
        'category': MODULE,
        'chassis': 'cDAQ1',
        'simulated': False,
        'ai': [FINITE, CONTINUOUS, HWTSP],
        'ao': [],
    },
    'cDAQ1Mod2': {
        'category': MODULE,
        'chassis': 'cDAQ1',
        'simulated': False,
        'ai': [],
        'ao': [FINITE, CONTINUOUS, HWTSP],
    },
    'cDAQ1Mod3': {
        'category': MODULE,
        'chassis': 'cDAQ1',
        'simulated': False,
        'ai': [],
        'ao': [FINITE, CONTINUOUS, HWTSP],
    },
}
# An X Series board (PCIe-6343 class): on-demand or clocked, no AO watchdog.
XSERIES = {
    'Dev1': {
        'category': X_SERIES,
        'chassis': '',
        'simulated': False,
        'ai': [FINITE, CONTINUOUS],
        'ao': [FINITE, CONTINUOUS],
    }
}


class FakeDaqmx:
    """The model behind the mocked interpreter; ``calls`` is every DAQmx call in order."""

    def __init__(
        self,
        devices=CDAQ,
        *,
        ai_volts=(1.25, 3.75),
        clear_needs_reset=False,
        ao_expiry_supported=True,
        timeout_readback_s=None,
    ):
        from nidaqmx._base_interpreter import BaseInterpreter

        self.devices = {k: dict(v) for k, v in devices.items()}
        self.ai_volts = tuple(ai_volts)
        self.clear_needs_reset = clear_needs_reset
        self.ao_expiry_supported = ao_expiry_supported
        self.timeout_readback_s = timeout_readback_s
        self.errors = collections.defaultdict(collections.deque)
        self.interpreter = mock.create_autospec(BaseInterpreter, instance=True)
        self.tasks = {}  # handle -> dict(name, kind, host set, channels, state...)
        self.chassis_expired = set()  # expired before any task of this run (a dead host)
        self.outputs = {}  # physical AO channel -> V
        self.writes = []
        self._next = 0
        for name in dir(BaseInterpreter):
            if name.startswith('_') or not callable(getattr(BaseInterpreter, name)):
                continue
            handler = getattr(self, f'_{name}', None) or self._unexpected(name)
            getattr(self.interpreter, name).side_effect = self._wrap(name, handler)
        # What nidaqmx asks of the driver's version (a property): NI-DAQmx 2024 Q4.
        type(self.interpreter).driver_version = mock.PropertyMock(return_value=(24, 8, 0))

    # -- installing it under nidaqmx ------------------------------------------------------

    @contextlib.contextmanager
    def installed(self):
        """Every nidaqmx object made inside gets this interpreter."""
        with mock.patch('nidaqmx.utils._select_interpreter', autospec=True) as select:
            select.return_value = self.interpreter
            yield self

    @property
    def calls(self):
        """``(method, args)`` of every interpreter call, in order."""
        return [(c[0], c[1]) for c in self.interpreter.mock_calls if c[0]]

    def names(self):
        return [name for name, _ in self.calls]

    def inject(self, method, code, message='injected DAQmx error', count=1):
        """The next ``count`` calls of ``method`` raise DaqError ``code``."""
        for _ in range(count):
            self.errors[method].append((code, message))

    def _wrap(self, name, fn):
        def call(*args, **kwargs):
            if self.errors[name]:
                import nidaqmx.errors

                code, message = self.errors[name].popleft()
                raise nidaqmx.errors.DaqError(message, code)
            return fn(*args, **kwargs)

        return call

    @staticmethod
    def _unexpected(name):
        def refuse(*args, **kwargs):
            raise AssertionError(f'DAQmx call the model does not know: {name}{args}')

        return refuse

    @staticmethod
    def _raise(code, message):
        import nidaqmx.errors

        raise nidaqmx.errors.DaqError(message, code)

    # -- the hardware rules -------------------------------------------------------------------

    def host_of(self, device):
        dev = self.devices[device]
        return dev['chassis'] or device

    def watchdogs(self):
        return {h: t for h, t in self.tasks.items() if t['kind'] == 'watchdog'}

    def expire(self, host):
        """The watchdog on ``host`` timed out: its AO channels to the expiry state."""
        for task in self.watchdogs().values():
            if task['host'] == host and task['state'] == 'running':
                task['expired'] = True
                for channel, volts in task['expiry'].items():
                    self.outputs[channel] = volts

    def _handle(self, kind, name, host=None):
        self._next += 1
        handle = f'{kind}{self._next}:{name}'
        self.tasks[handle] = {
            'kind': kind,
            'name': name,
            'hosts': set(),
            'channels': [],
            'state': 'created',
            'host': host,
            'expired': False,
            'expiry': {},
            'timeout': None,
            'timing': None,
        }
        return handle

    def _others(self, host, state):
        return [
            t
            for t in self.tasks.values()
            if t['kind'] != 'watchdog' and host in t['hosts'] and t['state'] in state
        ]

    # -- interpreter methods (each named after the BaseInterpreter method) ---------------------

    def _get_system_info_attribute_string(self, attribute):
        assert attribute == 0x193B, hex(attribute)  # device names
        return ', '.join(self.devices)

    def _get_device_attribute_int32(self, device, attribute):
        assert attribute == 0x29A9, hex(attribute)  # product category
        return self.devices[device]['category']

    def _get_device_attribute_string(self, device, attribute):
        assert attribute == 0x29B7, hex(attribute)  # chassis of a module
        return self.devices[device]['chassis']

    def _get_device_attribute_bool(self, device, attribute):
        assert attribute == 0x22CA, hex(attribute)  # is simulated
        return self.devices[device]['simulated']

    def _get_device_attribute_int32_array(self, device, attribute):
        assert attribute in (0x2FDC, 0x2FDD), hex(attribute)  # AI / AO sample modes
        return list(self.devices[device]['ai' if attribute == 0x2FDC else 'ao'])

    def _reset_device(self, device):
        self.chassis_expired.discard(device)
        for task in self.tasks.values():
            if task['host'] == device or device in task['hosts']:
                task['expired'] = False
                if task['state'] == 'running':
                    task['state'] = 'aborted'
        for channel in self.outputs:
            if self.host_of(channel.split('/')[0]) == device:
                self.outputs[channel] = 0.0

    def _create_task(self, name):
        return self._handle('task', name), True

    def _create_watchdog_timer_task_ex(self, device, name, timeout):
        host = device
        if self._others(host, ('committed', 'running')):
            self._raise(-201477, 'cannot reserve a watchdog task while other tasks are reserved')
        handle = self._handle('watchdog', name, host)
        self.tasks[handle]['timeout'] = timeout
        self.tasks[handle]['expired'] = host in self.chassis_expired
        return handle, True

    def _cfg_watchdog_ao_expir_states(self, task, channels, states, output_types):
        if not self.ao_expiry_supported:
            self._raise(-200662, 'the watchdog timer is not supported for these channels')
        from nidaqmx.utils import unflatten_channel_string

        for channel, volts, kind in zip(
            unflatten_channel_string(channels), states, output_types, strict=True
        ):
            assert kind == VOLTAGE_EXPIRY
            self.tasks[task]['expiry'][channel] = float(volts)
            self.tasks[task]['expiry_kind'] = int(kind)

    def _get_watchdog_attribute_double(self, task, lines, attribute):
        if attribute == 0x21A9:  # timeout
            t = self.tasks[task]['timeout']
            return t if self.timeout_readback_s is None else self.timeout_readback_s
        assert attribute == 0x305F, hex(attribute)  # AO expiration state of `lines`
        return self.tasks[task]['expiry'][lines]

    def _get_watchdog_attribute_int32(self, task, lines, attribute):
        assert attribute == 0x305E, hex(attribute)  # AO expiry output type
        assert lines in self.tasks[task]['expiry']
        return self.tasks[task]['expiry_kind']

    def _get_watchdog_attribute_bool(self, task, lines, attribute):
        assert attribute == 0x21A8, hex(attribute)  # expired
        return self.tasks[task]['expired']

    def _control_watchdog_task(self, task, action):
        t = self.tasks[task]
        if action == RESET_TIMER:
            if t['expired']:
                self._raise(-200644, 'cannot reset an expired watchdog timer')
        elif action == CLEAR_EXPIRATION:
            if not self.clear_needs_reset:
                t['expired'] = False
                self.chassis_expired.discard(t['host'])
        else:
            raise AssertionError(action)

    def _create_ai_voltage_chan(self, task, channel, name, terminal, lo, hi, units, scale):
        self.tasks[task].setdefault('kind_io', 'ai')
        self.tasks[task]['channels'].append(channel)
        self.tasks[task]['hosts'].add(self.host_of(channel.split('/')[0]))

    def _create_ao_voltage_chan(self, task, channel, name, lo, hi, units, scale):
        self.tasks[task]['kind_io'] = 'ao'
        self._create_ai_voltage_chan(task, channel, name, None, lo, hi, units, scale)
        self.outputs.setdefault(channel, 0.0)

    def _internal_get_last_created_chan(self):
        raise NotImplementedError

    def _cfg_samp_clk_timing(self, task, rate, source, active_edge, sample_mode, samps):
        self.tasks[task]['timing'] = sample_mode

    def _get_timing_attribute_int32(self, task, attribute):
        assert attribute == 0x1300, hex(attribute)  # sample mode
        return self.tasks[task]['timing']

    def _get_task_attribute_uint32(self, task, attribute):
        assert attribute == 0x2181, hex(attribute)  # number of channels
        return len(self.tasks[task]['channels'])

    def _get_task_attribute_string(self, task, attribute):
        if attribute == 0x1273:  # channel names
            return ', '.join(self.tasks[task]['channels'])
        assert attribute == 0x1276, hex(attribute)  # name
        return self.tasks[task]['name']

    def _get_chan_attribute_int32(self, task, channel, attribute):
        if attribute == 0x695:  # AI measurement type: voltage
            return 10322
        if attribute == 0x1108:  # AO output type: voltage
            return 10322
        assert attribute == 0x187F, hex(attribute)  # channel type
        return 10100 if self.tasks[task]['kind_io'] == 'ai' else 10102

    def _get_read_attribute_uint32(self, task, attribute):
        assert attribute == 0x217B, hex(attribute)  # channels read
        return len(self.tasks[task]['channels'])

    def _get_read_attribute_string(self, task, attribute):
        assert attribute == 0x1823, hex(attribute)  # channels to read
        return ', '.join(self.tasks[task]['channels'])

    def _get_timing_attribute_uint64(self, task, attribute):
        assert attribute == 0x1310, hex(attribute)  # samples per channel
        return 1

    def _get_write_attribute_uint32(self, task, attribute):
        assert attribute == 0x217E, hex(attribute)  # channels written
        return len(self.tasks[task]['channels'])

    def _task_control(self, task, action):
        t = self.tasks[task]
        if action == 3:  # TASK_COMMIT
            if t['kind'] == 'watchdog':
                if self._others(t['host'], ('committed', 'running')):
                    self._raise(
                        -201477, 'cannot reserve a watchdog task while other tasks are reserved'
                    )
            if t['state'] == 'created':
                t['state'] = 'committed'
        else:
            raise AssertionError(f'task control {action}')

    def _start_task(self, task):
        t = self.tasks[task]
        if t['kind'] == 'watchdog' and self._others(t['host'], ('running',)):
            self._raise(-201477, 'the watchdog task cannot start while other tasks run')
        t['state'] = 'running'

    def _stop_task(self, task):
        self.tasks[task]['state'] = 'committed'

    def _clear_task(self, task):
        self.tasks[task]['state'] = 'cleared'

    def _read_analog_f64(self, task, samples, timeout, fill_mode, data):
        assert self.tasks[task]['state'] == 'running'
        data.flat[:] = self.ai_volts[: data.size]
        return data, 1  # as LibraryInterpreter returns

    def _write_analog_f64(self, task, samples, auto_start, timeout, fill_mode, data):
        t = self.tasks[task]
        assert t['state'] == 'running'
        for dog in self.watchdogs().values():
            if dog['expired'] and dog['host'] in t['hosts']:
                self._raise(-200678, 'write failed because the watchdog timer expired')
        values = numpy.array(data, dtype=float)
        for channel, volts in zip(t['channels'], values, strict=True):
            self.outputs[channel] = float(volts)
        self.writes.append(tuple(values))
        return 1
