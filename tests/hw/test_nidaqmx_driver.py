"""The nidaqmx back-end through nidaqmx 1.7's real Python layer on a mocked driver interpreter.

``nidaqmx_fake.FakeDaqmx`` replaces only the interpreter (the ctypes layer over
libnidaqmx), as nidaqmx-python's own unit tests do: Task, WatchdogTask, Device and the
stream readers/writers are nidaqmx's code.  The tests assert the DAQmx calls themselves
(order, channels, enums, timeouts), the watchdog's life and what happens on DAQmx errors,
on the back-end and through hw_bridge.  The last test runs on NI's simulated devices; it
needs NI's driver, so only ``make test-ni-driver`` collects it (marker ``ni_driver``).
"""

import os
import shutil
import subprocess

import pytest
from lifecycle_msgs.msg import Transition
from nidaqmx_fake import CDAQ, HWTSP, VOLTAGE_EXPIRY, XSERIES, FakeDaqmx

from airgait_hw.devices import DeviceError
from airgait_hw.devices import nidaq as nidaq_module
from airgait_hw.devices.nidaq import NidaqmxDevice

pytestmark = [pytest.mark.live, pytest.mark.timeout(180)]

pytest_plugins = ['hwtest']

AI = 'cDAQ1Mod1/ai0,cDAQ1Mod1/ai1'
AO = (
    'cDAQ1Mod2/ao0',
    'cDAQ1Mod2/ao1',
    'cDAQ1Mod2/ao2',
    'cDAQ1Mod2/ao3',
    'cDAQ1Mod3/ao0',
    'cDAQ1Mod3/ao1',
)
RSE, VOLTS, COMMIT = 10083, 10348, 3
WALK_V = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)


class Clock:
    """time.monotonic for the back-end, moved by the test."""

    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(nidaq_module.time, 'monotonic', c)
    return c


def opened(fake, **kw):
    dev = NidaqmxDevice(ai_channels=AI, ao_channels=','.join(AO), **kw)
    dev.open()
    return dev


def index(calls, name, *args):
    """Position of the first call ``name`` whose leading arguments are ``args``."""
    for i, (n, a) in enumerate(calls):
        if n == name and tuple(a[: len(args)]) == args:
            return i
    raise AssertionError(f'no call {name}{args} in {[n for n, _ in calls]}')


def handle(fake, name):
    return next(h for h, t in fake.tasks.items() if t['name'] == name)


# -- open: what is created, in which order ------------------------------------------------------


def test_open_reserves_the_chassis_watchdog_before_any_other_task(clock):
    fake = FakeDaqmx()
    with fake.installed():
        dev = opened(fake)
        calls = fake.calls
        # On the chassis, not on the module hosting the channels; the bridge's 100 ms.
        i_dog = index(calls, 'create_watchdog_timer_task_ex', 'cDAQ1')
        assert calls[i_dog][1][2] == pytest.approx(0.1)
        assert not [
            c for c in calls if c[0] == 'create_watchdog_timer_task_ex' and c[1][0] != 'cDAQ1'
        ]
        dog = handle(fake, 'airgait_watchdog_cDAQ1')
        i_cfg = index(calls, 'cfg_watchdog_ao_expir_states', dog)
        _, channels, states, kinds = calls[i_cfg][1]
        from nidaqmx.utils import unflatten_channel_string

        assert unflatten_channel_string(channels) == list(AO)  # all six, one call
        assert list(states) == [0.0] * 6 and list(kinds) == [VOLTAGE_EXPIRY] * 6
        i_commit = index(calls, 'task_control', dog, COMMIT)
        i_first_task = index(calls, 'create_task')
        assert i_dog < i_cfg < i_commit < i_first_task
        # Read back before anything else is made: timeout, each channel's expiry, not expired.
        between = [n for n, _ in calls[i_commit + 1 : i_first_task]]
        assert between.count('get_watchdog_attribute_int32') == 6
        assert between.count('get_watchdog_attribute_double') == 7
        assert 'get_watchdog_attribute_bool' in between
        # Not started at open: an inactive bridge writes nothing.
        assert ('start_task', (dog,)) not in calls and not dev.armed

        ai, ao = handle(fake, 'airgait_pots'), handle(fake, 'airgait_regulators')
        assert [a[1:] for n, a in calls if n == 'create_ai_voltage_chan'] == [
            ('cDAQ1Mod1/ai0', '', RSE, 0.0, 5.0, VOLTS, ''),
            ('cDAQ1Mod1/ai1', '', RSE, 0.0, 5.0, VOLTS, ''),
        ]
        assert [a[1:] for n, a in calls if n == 'create_ao_voltage_chan'] == [
            (c, '', 0.0, 10.0, VOLTS, '') for c in AO
        ]
        # Hardware-timed single point where the modules offer it, at the bridge's rate.
        for task in (ai, ao):
            i = index(calls, 'cfg_samp_clk_timing', task)
            assert calls[i][1][1] == 500.0 and calls[i][1][4] == HWTSP
            assert index(calls, 'task_control', task, COMMIT) < index(calls, 'start_task', task)
        assert dev.timing == {
            'ai': 'hardware-timed single point',
            'ao': 'hardware-timed single point',
        }
        dev.close()
        assert fake.names()[-3:] == ['clear_task'] * 3
        assert fake.calls[-1] == ('clear_task', (dog,))  # reserved first, released last


def test_arm_starts_the_watchdog_while_nothing_else_runs_and_disarm_stops_it(clock):
    fake = FakeDaqmx()
    with fake.installed():
        dev = opened(fake)
        dog = handle(fake, 'airgait_watchdog_cDAQ1')
        ai, ao = handle(fake, 'airgait_pots'), handle(fake, 'airgait_regulators')
        n0 = len(fake.calls)
        dev.arm()
        calls = fake.calls[n0:]
        order = [(n, a[0]) for n, a in calls if n in ('start_task', 'stop_task')]
        assert order == [
            ('stop_task', ao),
            ('stop_task', ai),
            ('start_task', dog),
            ('start_task', ai),
            ('start_task', ao),
        ]
        assert ('get_watchdog_attribute_double', (dog, '', 0x21A9)) in calls  # read back
        assert calls[-1] == ('control_watchdog_task', (dog, 0))  # first reset
        assert dev.armed and dev.stats()['watchdog_armed'] is True
        n1 = len(fake.calls)
        dev.disarm()
        assert fake.calls[n1:] == [('stop_task', (dog,))] and not dev.armed
        # Disarmed, idle writes (configure's vent, the calibrate command) never expire.
        fake.expire('cDAQ1')
        assert dev.write_outputs((0.0,) * 6) is True and not dev.watchdog_expired()
        dev.arm()
        dev.arm()  # idempotent
        assert sum(1 for n, a in fake.calls if n == 'start_task' and a[0] == dog) == 2
        dev.close()


def test_a_cycle_is_two_driver_calls_on_preallocated_buffers_and_a_timed_reset(clock):
    fake = FakeDaqmx(ai_volts=(1.25, 3.75))
    with fake.installed():
        # Binary-exact times: 512 Hz cycles, a reset every 1/64 s (every 8th cycle).
        dev = opened(fake, kick_s=1.0 / 64.0)
        dev.arm()
        n0 = len(fake.calls)
        for _ in range(100):
            clock.t += 1.0 / 512.0
            assert dev.read_joint_volts() == (1.25, 3.75)
            assert dev.write_outputs(WALK_V) is True
        calls = fake.calls[n0:]
        reads = [a for n, a in calls if n == 'read_analog_f64']
        writes = [a for n, a in calls if n == 'write_analog_f64']
        kicks = [a for n, a in calls if n == 'control_watchdog_task']
        assert len(reads) == len(writes) == 100
        assert len(kicks) == 12  # at cycles 8, 16, ..., 96
        assert len(calls) == 212  # nothing else: no per-call attribute read
        assert all(a[1] == 1 and a[2] == 0.01 for a in reads)  # 1 sample, 10 ms
        assert all(a[1] == 1 and a[2] is False and a[3] == 0.01 for a in writes)
        assert len({id(a[-1]) for a in reads}) == 1 and len({id(a[-1]) for a in writes}) == 1
        assert fake.writes[-1] == WALK_V
        assert [fake.outputs[c] for c in AO] == list(WALK_V)
        dev.close()


# -- what is refused ----------------------------------------------------------------------------


def test_an_x_series_board_cannot_arm_an_ao_watchdog_and_is_refused(clock):
    fake = FakeDaqmx(XSERIES, ao_expiry_supported=False)
    with fake.installed():
        dev = NidaqmxDevice(
            ai_channels='Dev1/ai0,Dev1/ai1', ao_channels=','.join(f'Dev1/ao{i}' for i in range(6))
        )
        with pytest.raises(DeviceError, match='cannot arm the hardware watchdog'):
            dev.open()
        assert fake.names().count('create_task') == 0  # refused before any other task
        assert all(t['state'] == 'cleared' for t in fake.tasks.values())
        # Bench only: no watchdog, on-demand timing (the board has no HWTSP), arm a no-op.
        bench = NidaqmxDevice(
            ai_channels='Dev1/ai0,Dev1/ai1',
            require_watchdog=False,
            ao_channels=','.join(f'Dev1/ao{i}' for i in range(6)),
        )
        bench.open()
        assert bench.stats()['hardware_watchdog'] is False
        assert bench.timing == {'ai': 'on demand', 'ao': 'on demand'}
        assert 'cfg_samp_clk_timing' not in fake.names()
        bench.arm()
        assert bench.write_outputs(WALK_V) and not bench.armed
        bench.close()


def test_a_simulated_device_is_refused_when_a_watchdog_is_required(clock):
    devices = {k: dict(v, simulated=True) for k, v in CDAQ.items()}
    fake = FakeDaqmx(devices)
    with fake.installed():
        with pytest.raises(DeviceError, match='simulated device'):
            opened(fake)
        assert 'create_watchdog_timer_task_ex' not in fake.names()
        dev = opened(fake, require_watchdog=False)
        dev.close()


def test_a_watchdog_that_reads_back_otherwise_is_refused(clock):
    fake = FakeDaqmx(timeout_readback_s=0.2)
    with fake.installed():
        with pytest.raises(DeviceError, match='reads back a 0.2 s timeout'):
            opened(fake)


def test_another_task_holding_the_chassis_is_named(clock):
    fake = FakeDaqmx()
    fake.inject('create_watchdog_timer_task_ex', -201477)
    with fake.installed():
        with pytest.raises(DeviceError, match='Another task holds the device'):
            opened(fake)


def test_the_fake_enforces_nis_order():
    # Independent of the back-end: the model refuses a watchdog reserved after other tasks,
    # so the order asserted above is one the model would also have caught.
    import nidaqmx
    import nidaqmx.system.watchdog

    fake = FakeDaqmx()
    with fake.installed():
        task = nidaqmx.Task('other')
        task.ao_channels.add_ao_voltage_chan('cDAQ1Mod2/ao0')
        task.control(nidaqmx.constants.TaskMode.TASK_COMMIT)
        with pytest.raises(nidaqmx.errors.DaqError) as err:
            nidaqmx.system.watchdog.WatchdogTask('cDAQ1', timeout=0.1)
        assert err.value.error_code == -201477
        task.close()


# -- expiry, timeouts, DAQmx errors ------------------------------------------------------------


def test_an_expiry_is_reported_once_cleared_before_the_vent_and_never_re_pressurizes(clock):
    fake = FakeDaqmx()
    with fake.installed():
        dev = opened(fake)
        dev.arm()
        assert dev.write_outputs(WALK_V)
        fake.expire('cDAQ1')  # the host stalled 100 ms
        assert [fake.outputs[c] for c in AO] == [0.0] * 6
        clock.t += 0.002
        assert dev.write_outputs(WALK_V) is False  # -200678: not applied ...
        assert [fake.outputs[c] for c in AO] == [0.0] * 6  # ... and not retried
        dog = handle(fake, 'airgait_watchdog_cDAQ1')
        assert ('control_watchdog_task', (dog, 1)) not in fake.calls
        assert dev.watchdog_expired() is True  # the bridge latches its e-stop
        assert ('control_watchdog_task', (dog, 1)) in fake.calls  # cleared, then ...
        assert dev.write_outputs((0.0,) * 6) is True  # ... the vent goes through
        assert dev.watchdog_expired() is False
        assert dev.stats()['watchdog_expirations'] == 1 and dev.stats()['device_resets'] == 0
        dev.close()


def test_an_expiry_that_only_a_reset_clears_resets_the_chassis_and_rebuilds(clock, caplog):
    fake = FakeDaqmx(clear_needs_reset=True)  # cDAQ-9185/9189
    with fake.installed():
        dev = opened(fake)
        dev.arm()
        fake.expire('cDAQ1')
        assert dev.write_outputs(WALK_V) is False
        n0 = len(fake.calls)
        with caplog.at_level('WARNING'):
            assert dev.watchdog_expired() is True
        calls = fake.calls[n0:]
        i_reset = index(calls, 'reset_device', 'cDAQ1')
        # Rebuilt in NI's order, and armed again because it was armed.
        i_dog = index(calls[i_reset:], 'create_watchdog_timer_task_ex', 'cDAQ1')
        i_task = index(calls[i_reset:], 'create_task')
        assert i_dog < i_task
        assert dev.armed and dev.stats()['device_resets'] == 1
        assert 'device reset' in dev.stats()['last_recovery']
        assert 'did not clear' in caplog.text
        assert dev.write_outputs((0.0,) * 6) is True
        assert [fake.outputs[c] for c in AO] == [0.0] * 6
        dev.close()


@pytest.mark.parametrize('needs_reset', [False, True])
def test_a_chassis_left_expired_by_a_dead_host_is_unlocked_at_open(clock, caplog, needs_reset):
    fake = FakeDaqmx(clear_needs_reset=needs_reset)
    fake.chassis_expired.add('cDAQ1')
    with fake.installed():
        with caplog.at_level('WARNING'):
            dev = opened(fake)
        assert 'expired before this run' in caplog.text
        assert (
            ('reset_device', ('cDAQ1',)) in fake.calls
            if needs_reset
            else 'reset_device' not in fake.names()
        )
        assert dev.stats()['device_resets'] == int(needs_reset)
        # Unlocked before the AI/AO tasks were made, so configure's vent goes through.
        i_reset_or_clear = max(
            i
            for i, (n, a) in enumerate(fake.calls)
            if n in ('reset_device', 'control_watchdog_task')
        )
        assert i_reset_or_clear < index(fake.calls, 'create_task')
        assert dev.write_outputs((0.0,) * 6) is True
        dev.arm()
        assert dev.write_outputs(WALK_V) is True
        dev.close()


@pytest.mark.parametrize(
    ('method', 'code', 'word'),
    [
        ('read_analog_f64', -200284, 'read timed out after 10 ms'),
        ('write_analog_f64', -200474, 'write timed out after 10 ms'),
        ('write_analog_f64', -201003, 'write failed'),  # device cannot be accessed
    ],
)
def test_a_timeout_or_driver_error_is_a_device_error(clock, method, code, word):
    fake = FakeDaqmx()
    with fake.installed():
        dev = opened(fake)
        dev.arm()
        fake.inject(method, code)
        with pytest.raises(DeviceError, match=word):
            dev.read_joint_volts()
            dev.write_outputs(WALK_V)
        dev.close()


def test_a_missed_sample_clock_is_a_lost_sample_and_three_in_a_row_a_device_error(clock):
    fake = FakeDaqmx()
    with fake.installed():
        dev = opened(fake)
        dev.arm()
        fake.inject('read_analog_f64', -209800)  # read not complete before clock
        assert dev.read_joint_volts() is None
        assert dev.read_joint_volts() == (1.25, 3.75)  # the next one is fine
        fake.inject('write_analog_f64', -209801)
        assert dev.write_outputs(WALK_V) is False  # unconfirmed, not failed
        assert dev.stats()['late_samples'] == 2
        assert dev.write_outputs(WALK_V) is True  # in time again: the row restarts
        fake.inject('read_analog_f64', -209802, count=3)
        assert dev.read_joint_volts() is None
        assert dev.read_joint_volts() is None
        with pytest.raises(DeviceError, match='3 sample clocks missed in a row'):
            dev.read_joint_volts()
        dev.close()


def test_a_failed_arm_leaves_it_disarmed_and_the_vent_possible(clock):
    fake = FakeDaqmx()
    with fake.installed():
        dev = opened(fake)
        fake.inject('start_task', -201477)  # the watchdog's start refused
        with pytest.raises(DeviceError, match='cannot arm the watchdog'):
            dev.arm()
        assert not dev.armed
        assert dev.write_outputs((0.0,) * 6) is True
        dev.close()


# -- through hw_bridge ---------------------------------------------------------------------------


def _bridge_device(**kw):
    return NidaqmxDevice(
        ai_channels=AI, ao_channels=','.join(AO), watchdog_s=0.1, rate_hz=200.0, **kw
    )


def _walk_pa():
    return (100000.0, 200000.0, 300000.0, 150000.0, 250000.0, 50000.0)


@pytest.mark.live
@pytest.mark.timeout(120)
def test_bridge_lifecycle_arms_on_activate_disarms_on_deactivate(rig_factory):
    fake = FakeDaqmx(ai_volts=(2.5, 2.5))
    with fake.installed():
        rig = rig_factory('nilife', dev=_bridge_device(), rate_hz=200.0)
        dev = rig.device
        assert rig.transition(Transition.TRANSITION_CONFIGURE)
        assert not dev.armed and fake.writes == [(0.0,) * 6]
        dog = handle(fake, 'airgait_watchdog_cDAQ1')
        for _ in range(2):  # deactivate -> activate works
            assert rig.transition(Transition.TRANSITION_ACTIVATE)
            assert dev.armed
            assert rig.spin_until(lambda: fake.writes and any(fake.writes[-1]), command=_walk_pa())
            assert rig.transition(Transition.TRANSITION_DEACTIVATE)
            assert not dev.armed and fake.writes[-1] == (0.0,) * 6
            # The vent was written while still armed, then the watchdog stopped.
            calls = fake.calls
            assert index(calls[::-1], 'stop_task', dog) < index(calls[::-1], 'write_analog_f64')
        assert rig.node.guard.estop_reason is None
        assert rig.transition(Transition.TRANSITION_CLEANUP)
        assert all(t['state'] == 'cleared' for t in fake.tasks.values())


@pytest.mark.live
@pytest.mark.timeout(120)
def test_bridge_latches_the_estop_on_a_watchdog_expiry_and_vents(rig_factory):
    fake = FakeDaqmx(ai_volts=(2.5, 2.5))
    with fake.installed():
        rig = rig_factory('niexp', dev=_bridge_device(), rate_hz=200.0)
        rig.activate()
        assert rig.spin_until(lambda: fake.writes and any(fake.writes[-1]), command=_walk_pa())
        fake.inject('write_analog_f64', -200678)
        assert rig.spin_until(lambda: rig.node.guard.estop_reason is not None, command=_walk_pa())
        assert 'device watchdog expired' in rig.node.guard.estop_reason
        assert rig.spin_until(lambda: fake.writes[-1] == (0.0,) * 6, command=_walk_pa())
        vented_at = len(fake.writes) - 1
        # Stays vented: every write from the vent on, however many cycles a loaded machine
        # runs in this time (not "the last 20": a stalled loop writes fewer, and the last
        # 20 then reach back into the walk before the latch).
        assert rig.spin_until(
            lambda: len(fake.writes) >= vented_at + 20, timeout_s=10.0, command=_walk_pa()
        )
        assert all(not any(w) for w in fake.writes[vented_at:])
        assert rig.node.core.device_failed is None  # the device itself is fine


@pytest.mark.parametrize(
    ('method', 'code'), [('read_analog_f64', -200284), ('write_analog_f64', -200474)]
)
def test_bridge_treats_a_daqmx_timeout_as_a_device_error(rig_factory, method, code):
    fake = FakeDaqmx(ai_volts=(2.5, 2.5))
    with fake.installed():
        rig = rig_factory('nitmo', dev=_bridge_device(), rate_hz=200.0)
        rig.activate()
        assert rig.spin_until(lambda: fake.writes and any(fake.writes[-1]), command=_walk_pa())
        fake.inject(method, code)
        assert rig.spin_until(lambda: rig.node.core.device_failed is not None, command=_walk_pa())
        assert 'timed out' in rig.node.core.device_failed
        assert 'device error' in rig.node.guard.estop_reason
        # The failure is recorded first, then the vent is written (the driver still answers).
        assert rig.spin_until(lambda: fake.writes[-1] == (0.0,) * 6, timeout_s=2.0)


def test_bridge_configure_fails_with_the_reason_when_the_watchdog_cannot_be_reserved(rig_factory):
    fake = FakeDaqmx()
    fake.inject('create_watchdog_timer_task_ex', -201477)
    with fake.installed():
        rig = rig_factory('nires', dev=_bridge_device())
        assert not rig.transition(Transition.TRANSITION_CONFIGURE)
        assert 'Another task holds the device' in rig.node.last_error
        assert 'create_task' not in fake.names()


# -- NI's simulated devices, where the driver is installed ---------------------------------------

SIMULATED_INI = os.path.join(
    os.path.dirname(os.path.realpath(__file__)), 'data', 'ni_simulated_cdaq.ini'
)


def _ni_driver_missing():
    import nidaqmx.errors
    import nidaqmx.system

    try:
        version = nidaqmx.system.System.local().driver_version
    except nidaqmx.errors.DaqNotFoundError:
        return 'the NI-DAQmx driver (libnidaqmx) is not installed on this machine'
    if shutil.which('nidaqmxconfig') is None:
        return f'nidaqmxconfig (NI-DAQmx {version.major_version}) is not on PATH'
    return ''


@pytest.mark.ni_driver
def test_on_ni_simulated_devices():
    why = _ni_driver_missing()
    if why:
        pytest.fail(why)
    subprocess.run(
        ['nidaqmxconfig', '--import', SIMULATED_INI, '--replace'], check=True, timeout=120
    )
    with pytest.raises(DeviceError, match='simulated device'):
        NidaqmxDevice(
            ai_channels='SimMod1/ai0,SimMod1/ai1',
            ao_channels=','.join(f'SimMod2/ao{i}' for i in range(4)) + ',SimMod3/ao0,SimMod3/ao1',
        ).open()
    dev = NidaqmxDevice(
        ai_channels='SimMod1/ai0,SimMod1/ai1',
        require_watchdog=False,
        ao_channels=','.join(f'SimMod2/ao{i}' for i in range(4)) + ',SimMod3/ao0,SimMod3/ao1',
    )
    dev.open()
    try:
        hip_v, knee_v = dev.read_joint_volts()
        assert -0.5 <= hip_v <= 5.5 and -0.5 <= knee_v <= 5.5
        assert dev.write_outputs((0.0,) * 6) is True
    finally:
        dev.close()
