"""The serial DAQ firmware (firmware/serial_daq) on an emulated ATmega2560, for the tests.

``FirmwareDaq`` runs ``daqsim`` (simavr with the firmware, its USART0 on a pty, the analog
front end modelled) and offers what the tests use of the Python emulator
(``airgait_hw.devices.emulator.DaqEmulator``): ``port``, ``volts``, ``status_faults``,
``inject``, ``unplug``, ``log`` (every output change and every applied ``W``, with the
time the harness saw it on ``time.monotonic()``; ``device_log`` has the chip's own times),
``outputs_mv``, ``applied_since`` and ``counts`` (the
firmware's own counters, read from its RAM).  Faults on the line (a corrupted, lost or late
reply, a corrupted request) act between the pty and the UART; an ADC fault is a sagging
AVCC (the band-gap check sees it), an output stage fault a loop-back reading 10 V on an
output commanded to 0 V.

``firmware()`` builds the firmware and harness (``make -C firmware/serial_daq``) once per
session, or fails the test with the reason where the AVR toolchain or simavr is not
installed (``tools/setup_avr.sh`` installs them; ``make test`` runs it).
"""

import collections
import os
import shutil
import subprocess
import threading
import time

import pytest
from child_priority import EMULATOR_PRIORITY, realtime

from airgait_hw.devices import protocol

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.realpath(__file__))))
FIRMWARE_DIR = os.path.join(ROOT, 'firmware', 'serial_daq')
BUILD_DIR = os.path.join(FIRMWARE_DIR, 'build')
# The firmware's watchdog is fixed at build time; these are the builds the Makefile makes.
ELF_BY_WATCHDOG_MS = {100: 'airgait_daq.elf', 250: 'airgait_daq_wd250.elf'}
# The chip converts with 1024 codes of AVCC/1024 and reports the centre of the code
# (+-0.5 LSB); simavr's ADC scales by 1023 codes per 5 V instead of 1024 (up to 1 LSB low
# at full scale).  Two LSB (9.8 mV) covers both.
ADC_TOLERANCE_V = 2.0 * 5.0 / 1024
# Longest wait for one command to the harness, s (bounded: a dead harness fails the test).
COMMAND_TIMEOUT_S = 5.0
# After a change of the inputs: the pots are the mean of their last two conversions, one
# every 0.5 ms; a fault is declared after three checks 3.6 ms apart.
SETTLE_INPUT_S = 0.005
SETTLE_FAULT_S = 0.03

_built = {}


def toolchain_missing():
    """Why the firmware cannot be built and emulated here, or '' if it can."""
    missing = [
        tool for tool in ('avr-gcc', 'avr-objcopy', 'cc', 'make') if shutil.which(tool) is None
    ]
    if not os.path.exists('/usr/lib/avr/include/avr/io.h'):
        missing.append('avr-libc')
    if not os.path.exists('/usr/include/simavr/sim_avr.h'):
        missing.append('libsimavr-dev')
    if missing:
        return (
            f'AVR toolchain or simavr not installed ({", ".join(missing)}); '
            'tools/setup_avr.sh installs them (needs root and apt)'
        )
    return ''


def firmware():
    """Build (once) and return the build directory, or fail with the reason."""
    why = toolchain_missing()
    if why:
        pytest.fail(why)
    if 'ok' not in _built:
        result = subprocess.run(
            ['make', '-s', '-C', FIRMWARE_DIR], capture_output=True, text=True, timeout=300
        )
        _built['ok'] = result.returncode == 0
        _built['log'] = result.stdout + result.stderr
    assert _built['ok'], f'the firmware does not build:\n{_built["log"]}'
    return BUILD_DIR


class FirmwareDaq:
    """The firmware on simavr behind a pty, driven like ``DaqEmulator``."""

    adc_tolerance_v = ADC_TOLERANCE_V

    def __init__(self, hip_v=2.5, knee_v=2.5, *, watchdog_ms=100):
        if watchdog_ms not in ELF_BY_WATCHDOG_MS:
            raise ValueError(
                f'no firmware build with a {watchdog_ms} ms watchdog '
                f'(built: {sorted(ELF_BY_WATCHDOG_MS)})'
            )
        build = firmware()
        self.elf = os.path.join(build, ELF_BY_WATCHDOG_MS[watchdog_ms])
        self.harness = os.path.join(build, 'daqsim')
        self.watchdog_ms = watchdog_ms
        self._volts = (float(hip_v), float(knee_v))
        self._status_faults = 0
        self.port = None
        self.proc = None
        self.lines = []
        self.unplugged_at = None
        self._log = []
        self._chip_log = []
        self._ready = 0
        self._counts = None
        self._cond = threading.Condition()
        self._reader = None

    # -- the process ------------------------------------------------------------------

    def start(self):
        """Start the harness and wait for its pty; return self."""
        self.proc = subprocess.Popen(
            [self.harness, self.elf],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            # As the Python emulator: the chip it emulates is never starved by the host.
            preexec_fn=realtime(EMULATOR_PRIORITY),
        )
        self._reader = threading.Thread(target=self._read, name='daqsim-reader', daemon=True)
        self._reader.start()
        self._wait(lambda: self.port is not None, 'the pty')
        self.volts = self._volts
        return self

    def _read(self):
        for raw in self.proc.stdout:
            line = raw.rstrip('\n')
            with self._cond:
                parts = line.split()
                if line.startswith('OUT '):
                    outputs = tuple(int(v) for v in parts[4:10])
                    self._chip_log.append((float(parts[1]), parts[3], outputs))
                    self._log.append((float(parts[2]), parts[3], outputs))
                else:
                    self.lines.append(line)
                    if line.startswith('PORT '):
                        self.port = parts[1]
                    elif line == 'READY':
                        self._ready += 1
                    elif line.startswith('UNPLUGGED '):
                        self.unplugged_at = float(parts[2])
                    elif line.startswith('COUNTS'):
                        self._counts = collections.Counter(
                            {k: int(v) for k, v in (p.split('=') for p in parts[1:])}
                        )
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    def _wait(self, predicate, what, timeout_s=COMMAND_TIMEOUT_S):
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not predicate():
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    raise AssertionError(
                        f'daqsim: no {what} within {timeout_s:g} s\n' + '\n'.join(self.lines[-20:])
                    )
                self._cond.wait(min(left, 0.05))

    def _command(self, *commands):
        with self._cond:
            target = self._ready + len(commands)
        self.proc.stdin.write(''.join(f'{c}\n' for c in commands))
        self.proc.stdin.flush()
        self._wait(lambda: self._ready >= target, f'answer to {commands!r}')

    @property
    def output(self):
        return '\n'.join(self.lines)

    def stop(self, *_):
        """Quit the harness (bounded), return its exit status."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write('quit\n')
                self.proc.stdin.flush()
            except (BrokenPipeError, OSError):
                pass
        try:
            self.proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        if self._reader is not None:
            self._reader.join(timeout=2.0)
        return self.proc.returncode

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    # -- what the tests set and read -----------------------------------------------------

    @property
    def volts(self):
        return self._volts

    @volts.setter
    def volts(self, value):
        hip_v, knee_v = (float(v) for v in value)
        self._volts = (hip_v, knee_v)
        self._command(f'adc 0 {round(hip_v * 1000.0)}', f'adc 1 {round(knee_v * 1000.0)}')
        time.sleep(SETTLE_INPUT_S)

    @property
    def status_faults(self):
        return self._status_faults

    @status_faults.setter
    def status_faults(self, flags):
        self._status_faults = int(flags)
        adc = bool(flags & protocol.STATUS_ADC_FAULT)
        out = bool(flags & protocol.STATUS_OUTPUT_FAULT)
        self._command(f'avcc {4000 if adc else 5000}', f'loopback 0 {5000 if out else -1}')
        time.sleep(SETTLE_FAULT_S)

    def inject(self, fault, count=1, delay_s=0.0):
        """Queue a line fault: as ``DaqEmulator.inject``."""
        if fault not in ('corrupt_reply', 'drop_reply', 'delay_reply', 'corrupt_request'):
            raise ValueError(f'unknown fault {fault!r}')
        self._command(*[f'fault {fault} {delay_s * 1000.0:.3f}'] * count)

    def unplug(self):
        """Cut the cable: the harness closes the pty master; the firmware runs on."""
        self._command('unplug')
        self._wait(lambda: self.unplugged_at is not None, 'unplug')

    @property
    def counts(self):
        """The firmware's counters (``g_counts``): rx_frames, rx_corrupt, naks, ..."""
        with self._cond:
            self._counts = None
        self._command('counts')
        self._wait(lambda: self._counts is not None, 'counters')
        return self._counts

    @property
    def log(self):
        """``(t, source, outputs_mv)`` of every output change and applied ``W``.

        ``t`` is when the harness saw it (``time.monotonic()``), comparable with the times
        of other processes, as the Python emulator's log.
        """
        with self._cond:
            return list(self._log)

    @property
    def device_log(self):
        """The same entries on the chip's own clock: what times the firmware's watchdog."""
        with self._cond:
            return list(self._chip_log)

    def applied_since(self, t0):
        return [entry for entry in self.log if entry[0] >= t0]

    @property
    def outputs_mv(self):
        """The outputs the chip applies now (mV), after every OUT line it printed so far.

        The host sees the firmware's reply on the pty before this process may have read
        the harness's OUT line (its own stdout, read by a thread at normal priority): a
        command to the harness is answered only after every line printed before it.
        """
        self._command('counts')
        log = self.log
        return log[-1][2] if log else (0,) * 6
