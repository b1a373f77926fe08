"""The serial DAQ firmware itself on simavr: its watchdog timed, its refusals, ADC and checks.

The host-side protocol and fault tests run against the firmware in test_serial_pty.py and
test_faults.py; these speak raw frames to it (pyserial on the harness's pty) for what the
host never sends, and time the firmware's own watchdog on the chip's clock.  Skipped with
the reason where the AVR toolchain or simavr is not installed.
"""

import os
import subprocess
import time

import pytest
from firmware_sim import ADC_TOLERANCE_V, FIRMWARE_DIR, FirmwareDaq, firmware

from airgait_hw.devices import protocol
from airgait_hw.devices.serial_daq import SerialDaq

pytestmark = [pytest.mark.timing, pytest.mark.timeout(300)]

REPLY_TIMEOUT_S = 0.5


class Raw:
    """Frames to and from the firmware, bypassing the host back-end."""

    def __init__(self, port):
        import serial

        self.ser = serial.Serial(port, 1000000, timeout=0)
        self.buf = bytearray()

    def send(self, line):
        self.ser.write(line)

    def reply(self, timeout_s=REPLY_TIMEOUT_S):
        """The next line, or None within ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            end = self.buf.find(b'\n')
            if end >= 0:
                line = bytes(self.buf[: end + 1])
                del self.buf[: end + 1]
                return line
            self.buf.extend(self.ser.read(256))
            time.sleep(0.0005)
        return None

    def ask(self, kind, seq, fields=()):
        self.send(protocol.encode(kind, seq, fields))
        line = self.reply()
        assert line is not None, f'no reply to {kind},{seq}'
        return protocol.decode(line)

    def close(self):
        self.ser.close()


@pytest.fixture
def fw():
    with FirmwareDaq(hip_v=1.0, knee_v=4.0) as daq:
        yield daq


@pytest.fixture
def raw(fw):
    link = Raw(fw.port)
    yield link
    link.close()


def _framed(body):
    return b'$' + body + b'*' + f'{protocol.crc16(body):04X}'.encode() + b'\n'


@pytest.mark.parametrize('watchdog_ms', [0, 251])
def test_a_build_without_a_valid_watchdog_is_refused(watchdog_ms, tmp_path):
    firmware()
    out = subprocess.run(
        [
            'avr-gcc',
            '-mmcu=atmega2560',
            '-DF_CPU=16000000UL',
            f'-DWATCHDOG_MS={watchdog_ms}',
            '-std=gnu11',
            '-Os',
            '-o',
            str(tmp_path / 'x.elf'),
            os.path.join(FIRMWARE_DIR, 'airgait_daq.c'),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode != 0 and 'WATCHDOG_MS must be 1..250' in out.stderr


def test_identity(raw):
    assert raw.ask('H', 7) == ('I', 7, (1, 2, 6, 10000, 5000, 100))


# How much later than the frame the harness logs the outputs that frame set, s.
LOG_LATENCY_S = 50e-6


@pytest.mark.parametrize(('watchdog_ms', 'trials'), [(100, 4), (250, 2)])
def test_the_firmware_watchdog_vents_all_outputs_on_time(watchdog_ms, trials):
    """On the chip's clock: more than the period after the last W, within one 1 ms tick."""
    with FirmwareDaq(watchdog_ms=watchdog_ms) as daq:
        raw = Raw(daq.port)
        try:
            delays = []
            for trial in range(trials):
                n_logged = len(daq.device_log)
                kind, _, (status,) = raw.ask('W', trial, (1000, 2000, 3000, 4000, 5000, 10000))
                assert kind == 'K'
                # This W's own entry: on a loaded machine the harness can log it after the
                # reply, behind the previous trial's vent.
                deadline = time.monotonic() + 5.0
                while not [e for e in daq.device_log[n_logged:] if e[1] == 'W']:
                    assert time.monotonic() < deadline, daq.device_log[n_logged:]
                    time.sleep(0.001)
                t_w = next(e for e in daq.device_log[n_logged:] if e[1] == 'W')[0]
                time.sleep(watchdog_ms / 1000.0 + 0.05)
                vents = [e for e in daq.device_log if e[0] >= t_w and e[1] == 'watchdog']
                assert len(vents) == 1 and vents[0][2] == (0,) * 6, daq.log[-3:]
                delays.append(vents[0][0] - t_w)
                # Reported once (status bit 1), on the next reply of any kind.
                assert raw.ask('R', 100 + trial)[2][2] & protocol.STATUS_DEVICE_WATCHDOG
                assert not raw.ask('R', 200 + trial)[2][2] & protocol.STATUS_DEVICE_WATCHDOG
            print(
                f'\nfirmware watchdog {watchdog_ms} ms: vents '
                f'{", ".join(f"{d * 1e3:.2f}" for d in delays)} ms after the last W'
            )
            # The log times a W by the output change it made, up to ~20 us (two of the
            # harness's 10 us chunks) after the frame that restarted the watchdog: a vent
            # on the first tick past the period can log 8 us short of it.
            for d in delays:
                assert watchdog_ms / 1000.0 - LOG_LATENCY_S < d <= watchdog_ms / 1000.0 + 0.0012
        finally:
            raw.close()


def test_outputs_already_at_zero_are_not_a_watchdog_vent(fw, raw):
    assert raw.ask('W', 1, (0,) * 6)[0] == 'K'
    time.sleep(0.15)
    assert raw.ask('R', 2)[2][2] == 0
    assert fw.counts['watchdog_vents'] == 0


def test_range_checks_and_refusals(fw, raw):
    assert raw.ask('W', 1, (10000,) * 6)[0] == 'K'  # full scale: applied
    assert fw.outputs_mv == (10000,) * 6
    assert raw.ask('W', 2, (0, 0, 0, 0, 0, 10001)) == ('N', 2, (2,))  # above: refused ...
    assert fw.outputs_mv == (10000,) * 6  # ... never clipped
    raw.send(_framed(b'W,3,1,2,3,4,5'))  # 5 outputs
    assert protocol.decode(raw.reply(), known={'N': 1}) == ('N', 3, (1,))
    raw.send(_framed(b'R,4,1'))  # R with a field
    assert protocol.decode(raw.reply(), known={'N': 1}) == ('N', 4, (1,))
    raw.send(_framed(b'X,5'))  # unknown kind
    assert protocol.decode(raw.reply(), known={'N': 1}) == ('N', 5, (3,))
    counts = fw.counts
    assert counts['naks'] == 4 and counts['rx_corrupt'] == 0


@pytest.mark.parametrize(
    'line',
    [
        b'$R,1*' + f'{protocol.crc16(b"R,1"):04x}'.encode() + b'\n',  # lower-case CRC
        _framed(b'R,1')[:-6] + b'*0000\n',  # wrong CRC
        _framed(b'R,70000'),  # seq out of range
        _framed(b'W,1,1234567,0,0,0,0,0'),  # 7 digits
        _framed(b'r,1'),  # lower-case kind
        _framed(b'R,1,' + b','.join([b'1'] * 45)),  # over 96 bytes
        b'R,1*0000\n',  # no $
    ],
)
def test_a_frame_that_fails_the_crc_or_the_format_is_never_answered(fw, raw, line):
    raw.send(line)
    assert raw.reply(timeout_s=0.1) is None
    assert fw.counts['rx_corrupt'] == 1
    assert raw.ask('R', 9)[0] == 'A'  # and it resyncs


def test_sequence_numbers_are_echoed_across_the_wrap(raw):
    for seq in (0, 1, 65534, 65535, 0):
        assert raw.ask('R', seq)[1] == seq


def test_adc_sampling_of_both_potentiometers(fw):
    dev = SerialDaq(fw.port, timeout_s=0.05)
    dev.open()
    try:
        for hip_v, knee_v in ((0.0, 5.0), (0.01, 4.99), (1.234, 3.21), (2.5, 2.5), (4.321, 0.123)):
            fw.volts = (hip_v, knee_v)
            got = dev.read_joint_volts()
            assert got == pytest.approx((hip_v, knee_v), abs=ADC_TOLERANCE_V, rel=0.0)
    finally:
        dev.close()


def test_a_failed_output_stage_is_reported_and_vented(fw, raw):
    assert raw.ask('W', 1, (3000,) * 6)[0] == 'K'
    fw.status_faults = protocol.STATUS_OUTPUT_FAULT  # one loop-back reads 10 V
    kind, _, (_, _, status) = raw.ask('R', 2)
    assert status & protocol.STATUS_OUTPUT_FAULT
    assert fw.outputs_mv == (0,) * 6  # the firmware vented on its own
    assert raw.ask('W', 3, (3000,) * 6) == ('K', 3, (protocol.STATUS_OUTPUT_FAULT,))
    assert fw.outputs_mv == (0,) * 6  # and refuses to drive it
    fw.status_faults = 0
    assert raw.ask('R', 4)[2][2] == 0
    assert raw.ask('W', 5, (3000,) * 6) == ('K', 5, (0,))
    assert fw.outputs_mv == (3000,) * 6


def test_a_sagging_adc_reference_is_an_adc_fault(fw, raw):
    fw.status_faults = protocol.STATUS_ADC_FAULT  # AVCC at 4.0 V: band-gap off
    assert raw.ask('R', 1)[2][2] & protocol.STATUS_ADC_FAULT
    fw.status_faults = 0
    assert raw.ask('R', 2)[2][2] == 0
