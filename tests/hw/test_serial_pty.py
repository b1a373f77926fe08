"""The serial back-end end to end on a real pseudo-terminal pair, against both DAQ sides.

Every test that takes ``emu`` runs twice: against the Python emulator
(``airgait_hw.devices.emulator``) and against the reference firmware
(``firmware/serial_daq``) on an emulated ATmega2560 (``firmware_sim``; skipped with the
reason where the AVR toolchain or simavr is not installed).
"""

import os
import pty
import time

import pytest
from firmware_sim import FirmwareDaq

from airgait_hw.devices import DeviceError, make_device
from airgait_hw.devices.emulator import DaqEmulator
from airgait_hw.devices.protocol import STATUS_ADC_FAULT, STATUS_OUTPUT_FAULT
from airgait_hw.devices.serial_daq import SerialDaq

pytestmark = [pytest.mark.timing, pytest.mark.timeout(60)]

# Generous: these tests check the protocol, not timing; the emulator thread shares the GIL
# with the test, and a loaded machine can hold it for tens of ms.
TIMEOUT_S = 0.05  # and below the emulated DAQ's own 100 ms watchdog


@pytest.fixture(params=['python', 'firmware'])
def emu(request):
    kind = DaqEmulator if request.param == 'python' else FirmwareDaq
    emulator = kind(hip_v=2.345, knee_v=3.456).start()
    yield emulator
    emulator.stop()


def volts(emu, expected):
    """``expected`` within what the DAQ's ADC resolves (exact for the Python emulator)."""
    return pytest.approx(expected, abs=getattr(emu, 'adc_tolerance_v', 0.0), rel=0.0)


@pytest.fixture
def dev(emu):
    device = SerialDaq(emu.port, timeout_s=TIMEOUT_S, max_errors=3)
    device.open()
    yield device
    device.close()


def test_port_is_a_real_pty(emu):
    assert emu.port.startswith('/dev/pts/') and os.path.exists(emu.port)


def test_hello_read_and_write(emu, dev):
    assert dev.max_output_v == 10.0 and dev.device_watchdog_ms == 100
    assert dev.read_joint_volts() == volts(emu, (2.345, 3.456))
    emu.volts = (0.5, 4.5)
    assert dev.read_joint_volts() == volts(emu, (0.5, 4.5))
    assert dev.write_outputs((0.0, 1.0, 2.5, 6.6667, 9.9994, 10.0)) is True
    assert emu.outputs_mv == (0, 1000, 2500, 6667, 9999, 10000)
    assert emu.log[-1][1] == 'W'
    stats = dev.stats()
    assert stats['replies_corrupt'] == 0 and stats['exchanges_lost'] == 0


def test_made_by_name(emu):
    device = make_device('serial', port=emu.port, timeout_s=TIMEOUT_S)
    device.open()
    try:
        assert device.read_joint_volts() == volts(emu, (2.345, 3.456))
    finally:
        device.close()


def test_corrupted_reply_is_never_used(emu, dev):
    emu.inject('corrupt_reply')
    assert dev.read_joint_volts() is None
    s = dev.stats()
    assert s['replies_corrupt'] == 1 and s['exchanges_lost'] == 1 and s['failures_in_row'] == 1
    assert dev.read_joint_volts() == volts(emu, (2.345, 3.456))
    assert dev.stats()['failures_in_row'] == 0


def test_corrupted_request_is_not_applied(emu, dev):
    assert dev.write_outputs((1.0,) * 6)
    emu.inject('corrupt_request')
    assert dev.write_outputs((5.0,) * 6) is False
    assert emu.outputs_mv == (1000,) * 6
    assert emu.counts['rx_corrupt'] == 1
    assert dev.write_outputs((5.0,) * 6) is True
    assert emu.outputs_mv == (5000,) * 6


def test_dropped_reply_is_a_lost_sample_then_resync(emu, dev):
    emu.inject('drop_reply')
    assert dev.read_joint_volts() is None
    assert dev.stats()['exchanges_lost'] == 1
    # The next exchange resyncs.  A loaded machine can stall a process for longer than the 50 ms
    # read timeout (seen in a clean-clone CI run), so one more try is allowed before the
    # three-in-a-row limit; the first reading that arrives must be the right one.
    reading = dev.read_joint_volts()
    if reading is None:
        reading = dev.read_joint_volts()
    assert reading == volts(emu, (2.345, 3.456))


def test_late_reply_is_stale_and_ignored(emu, dev):
    emu.inject('delay_reply', delay_s=3 * TIMEOUT_S)
    assert dev.read_joint_volts() is None  # its reply is late
    emu.volts = (1.0, 4.0)
    time.sleep(5 * TIMEOUT_S)  # the late reply (2.345, 3.456) is queued
    assert dev.read_joint_volts() == volts(emu, (1.0, 4.0))  # ... and not taken for this
    assert dev.stats()['replies_stale'] == 1


def test_too_many_lost_exchanges_fail_the_device(emu, dev):
    emu.inject('drop_reply', count=3)
    assert dev.read_joint_volts() is None
    assert dev.write_outputs((0.0,) * 6) is False
    with pytest.raises(DeviceError, match='3 exchanges in a row'):
        dev.read_joint_volts()


def test_unplugged_device_raises_at_once(emu, dev):
    assert dev.read_joint_volts() is not None
    emu.unplug()
    t0 = time.monotonic()
    with pytest.raises(DeviceError, match='disconnected'):
        for _ in range(3):
            dev.read_joint_volts()
            dev.write_outputs((0.0,) * 6)
    assert time.monotonic() - t0 < 0.5


@pytest.mark.parametrize(
    ('flag', 'word'),
    [(STATUS_ADC_FAULT, 'ADC fault'), (STATUS_OUTPUT_FAULT, 'output stage fault')],
)
def test_fault_reported_by_the_daq_is_a_device_error(emu, dev, flag, word):
    emu.status_faults = flag
    with pytest.raises(DeviceError, match=word):
        dev.read_joint_volts()


def test_host_never_sends_what_the_daq_cannot_output(emu, dev):
    before = emu.counts['rx_frames']
    for bad in ((10.5,) + (0.0,) * 5, (-0.1,) + (0.0,) * 5, (float('nan'),) * 6, (1.0,) * 5):
        with pytest.raises(DeviceError):
            dev.write_outputs(bad)
    assert emu.counts['rx_frames'] == before


def test_daq_refuses_out_of_range_output(emu, dev):
    # Past the host's own check (a host bug): the firmware refuses and the host fails.
    with pytest.raises(DeviceError, match='output out of range'):
        dev._exchange('W', (12000,) * 6, 'K')
    assert emu.outputs_mv == (0,) * 6 and emu.counts['naks'] == 1


def test_daq_watchdog_vents_when_writes_stop(emu, dev):
    # Timed on the DAQ's own clock where it has one (the emulated chip's).
    log = (lambda: emu.device_log) if hasattr(emu, 'device_log') else (lambda: emu.log)
    assert dev.write_outputs((4.0,) * 6)
    # Applied, and (on the firmware) every line the chip printed before its reply is read.
    assert emu.outputs_mv == (4000,) * 6
    t_last = log()[-1][0]
    time.sleep(0.2)
    vent = [entry for entry in log() if entry[1] == 'watchdog']
    assert len(vent) == 1 and vent[0][2] == (0,) * 6
    assert 0.100 < vent[0][0] - t_last < 0.115
    assert dev.watchdog_expired() is False  # not reported yet
    dev.read_joint_volts()
    assert dev.stats()['device_watchdog_vents'] == 1
    assert dev.watchdog_expired() is True and dev.watchdog_expired() is False


def test_port_is_exclusive(emu, dev):
    other = SerialDaq(emu.port, timeout_s=TIMEOUT_S)
    with pytest.raises(DeviceError, match='cannot open'):
        other.open()


def test_missing_port():
    with pytest.raises(DeviceError, match='cannot open'):
        SerialDaq('/dev/does-not-exist').open()


def test_silent_port_is_not_a_daq():
    master, slave = pty.openpty()
    try:
        device = SerialDaq(os.ttyname(slave), open_timeout_s=0.2)
        t0 = time.monotonic()
        with pytest.raises(DeviceError, match='no AIRGAIT DAQ answered'):
            device.open()
        assert time.monotonic() - t0 < 0.5
    finally:
        os.close(master)
        os.close(slave)


def test_daq_without_watchdog_is_refused():
    with DaqEmulator(watchdog_ms=0) as emu:
        with pytest.raises(DeviceError, match='watchdog is 0 ms'):
            SerialDaq(emu.port, timeout_s=TIMEOUT_S).open()


def test_a_write_timeout_after_the_bytes_went_out_is_not_a_disconnect(emu, dev):
    # pyserial raises SerialTimeoutException when its write timeout passed by the time the
    # write returned, even when every byte was written (a host descheduled mid-write).
    import serial

    real_write = dev._ser.write

    def late_write(data):
        real_write(data)
        raise serial.SerialTimeoutException('Write timeout')

    dev._ser.write = late_write
    assert dev.write_outputs((2.0,) * 6) is True  # answered: not lost, not failed
    assert emu.outputs_mv == (2000,) * 6
    assert dev.stats()['write_timeouts'] == 1 and dev.stats()['exchanges_lost'] == 0
