"""A device emulator: the DAQ firmware's side of the AIRGAIT protocol on a pseudo-terminal.

It behaves as the README's protocol section requires of real firmware (replies, refusals,
its own watchdog that vents when ``W`` frames stop) and can inject the faults a serial link
has: a corrupted reply, a lost reply, a late reply, a corrupted request, an ADC fault and
an unplugged cable (the pty master is closed, so the host's port fails as a vanished USB
device does).  Every change of the outputs is logged with its monotonic time, so tests
can measure when the muscles were vented.

Run ``python -m airgait_hw.devices.emulator`` for a bench DAQ: it prints the port to give
hw_bridge (``-p device:=serial -p serial_port:=/dev/pts/N``) or ``hw_calibrate``.
"""

import argparse
import collections
import os
import pty
import random
import select
import signal
import sys
import threading
import time
import tty

from . import protocol


class DaqEmulator:
    """An emulated AIRGAIT DAQ on the master side of a fresh pty pair.

    Parameters
    ----------
    hip_v, knee_v : float
        Potentiometer voltages it reports, V (set ``volts`` to move the "leg").
    out_max_mv, adc_max_mv : int
        Output and ADC full scale, mV.
    watchdog_ms : int
        Its own watchdog: vent when no valid ``W`` frame arrives for this long, ms.
    noise_v : float
        Standard deviation of Gaussian noise added to each reading, V.
    seed : int
        Noise seed.

    Attributes
    ----------
    port : str
        The slave side, to open as a serial port (after :meth:`start`).
    outputs_mv : tuple of 6 int
        Outputs applied now, mV.
    log : list of (float, str, tuple)
        ``(monotonic s, source, outputs_mv)`` for every applied ``W`` (source ``'W'``) and
        every vent of its own watchdog (``'watchdog'``).
    """

    def __init__(
        self,
        hip_v=2.5,
        knee_v=2.5,
        *,
        out_max_mv=10000,
        adc_max_mv=5000,
        watchdog_ms=100,
        noise_v=0.0,
        seed=0,
    ):
        self.volts = (float(hip_v), float(knee_v))
        self.out_max_mv = int(out_max_mv)
        self.adc_max_mv = int(adc_max_mv)
        self.watchdog_ms = int(watchdog_ms)
        self.noise_v = float(noise_v)
        self.status_faults = 0
        self.outputs_mv = (0,) * 6
        self.log = []
        self.counts = collections.Counter()
        self.port = None
        self.unplugged_at = None
        self._rng = random.Random(seed)
        self._faults = collections.deque()
        self._delayed = []
        self._pending_status = 0
        self._last_w = None
        self._master = None
        self._slave = None
        self._buf = bytearray()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._unplug = threading.Event()
        self._thread = None

    # -- control from the test or bench --------------------------------------------------

    def start(self):
        """Create the pty pair and start answering; return self."""
        self._master, self._slave = pty.openpty()
        # Raw on both ends: no echo, no line editing, bytes pass as they are.
        tty.setraw(self._master)
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._thread = threading.Thread(target=self._run, name='daq-emulator', daemon=True)
        self._thread.start()
        return self

    def inject(self, fault, count=1, delay_s=0.0):
        """Queue a fault for the next replies or requests.

        ``fault`` is ``'corrupt_reply'`` (one character of the reply changed),
        ``'drop_reply'`` (no reply), ``'delay_reply'`` (the reply sent ``delay_s`` late)
        or ``'corrupt_request'`` (the next request arrives damaged).
        """
        if fault not in ('corrupt_reply', 'drop_reply', 'delay_reply', 'corrupt_request'):
            raise ValueError(f'unknown fault {fault!r}')
        with self._lock:
            for _ in range(count):
                self._faults.append((fault, float(delay_s)))

    def unplug(self):
        """Cut the cable: close the pty master; the firmware (watchdog) keeps running."""
        self._unplug.set()
        deadline = time.monotonic() + 2.0
        while self.unplugged_at is None and time.monotonic() < deadline:
            time.sleep(0.001)

    def stop(self):
        """Stop the emulator and close both ends."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def applied_since(self, t0):
        """Log entries at or after monotonic time ``t0``."""
        with self._lock:
            return [entry for entry in self.log if entry[0] >= t0]

    # -- the firmware ----------------------------------------------------------------------

    def _run(self):
        while not self._stop.is_set():
            if self._unplug.is_set() and self._master is not None:
                os.close(self._master)
                self._master = None
                self.unplugged_at = time.monotonic()
            if self._master is None:
                time.sleep(0.0005)
            else:
                ready, _, _ = select.select([self._master], [], [], 0.0005)
                if ready:
                    try:
                        data = os.read(self._master, 4096)
                    except OSError:
                        data = b''
                    self._buf.extend(data)
                    self._handle_lines()
                self._send_delayed()
            self._watchdog(time.monotonic())

    def _handle_lines(self):
        while True:
            end = self._buf.find(b'\n')
            if end < 0:
                if len(self._buf) > 4 * protocol.MAX_FRAME_BYTES:
                    self._buf.clear()
                    self.counts['rx_corrupt'] += 1
                return
            line = bytes(self._buf[: end + 1])
            del self._buf[: end + 1]
            self._handle(line)

    def _next_fault(self, kinds):
        with self._lock:
            if self._faults and self._faults[0][0] in kinds:
                return self._faults.popleft()
        return None

    def _handle(self, line):
        now = time.monotonic()
        self.counts['rx_frames'] += 1
        if self._next_fault(('corrupt_request',)):
            line = _damage(line)
        try:
            kind, seq, fields = protocol.decode(line)
        except protocol.FrameError:
            # A damaged request is never acted on, and never answered: its number is
            # not to be trusted either.
            self.counts['rx_corrupt'] += 1
            return
        if kind == 'H':
            self._reply(
                'I',
                seq,
                (
                    protocol.PROTOCOL_VERSION,
                    2,
                    6,
                    self.out_max_mv,
                    self.adc_max_mv,
                    self.watchdog_ms,
                ),
            )
        elif kind == 'R':
            readings = []
            for v in self.volts:
                v = v + (self._rng.gauss(0.0, self.noise_v) if self.noise_v else 0.0)
                readings.append(min(max(round(v * 1000.0), 0), self.adc_max_mv))
            self._reply('A', seq, (*readings, self._take_status()))
        elif kind == 'W':
            if any(v > self.out_max_mv for v in fields):
                self.counts['naks'] += 1
                self._reply('N', seq, (2,))
                return
            with self._lock:
                self.outputs_mv = tuple(fields)
                self._last_w = now
                self.log.append((now, 'W', self.outputs_mv))
            self._reply('K', seq, (self._take_status(),))
        else:
            self.counts['naks'] += 1
            self._reply('N', seq, (3,))

    def _take_status(self):
        status = self._pending_status | self.status_faults
        self._pending_status = 0
        return status

    def _reply(self, kind, seq, fields):
        frame = protocol.encode(kind, seq, fields)
        fault = self._next_fault(('corrupt_reply', 'drop_reply', 'delay_reply'))
        if fault is not None:
            self.counts[fault[0]] += 1
            if fault[0] == 'drop_reply':
                return
            if fault[0] == 'corrupt_reply':
                frame = _damage(frame)
            else:
                self._delayed.append((time.monotonic() + fault[1], frame))
                return
        self._write(frame)

    def _send_delayed(self):
        now = time.monotonic()
        due = [f for t, f in self._delayed if t <= now]
        self._delayed = [(t, f) for t, f in self._delayed if t > now]
        for frame in due:
            self._write(frame)

    def _write(self, frame):
        if self._master is None:
            return
        try:
            os.write(self._master, frame)
            self.counts['tx_frames'] += 1
        except OSError:
            self.counts['tx_errors'] += 1

    def _watchdog(self, now):
        with self._lock:
            if self._last_w is None or now - self._last_w <= self.watchdog_ms / 1000.0:
                return
            if any(self.outputs_mv):
                self.outputs_mv = (0,) * 6
                self.log.append((now, 'watchdog', self.outputs_mv))
                self.counts['watchdog_vents'] += 1
                self._pending_status |= protocol.STATUS_DEVICE_WATCHDOG
            self._last_w = None


def _damage(frame):
    """The frame with one payload character changed (what line noise does)."""
    data = bytearray(frame)
    i = 3 if len(data) > 4 else 0
    data[i] = ord('7') if data[i] != ord('7') else ord('3')
    return bytes(data)


def main(argv=None):
    """Run a bench emulator until SIGINT/SIGTERM, printing its port (SIGUSR1 unplugs it)."""
    parser = argparse.ArgumentParser(description='Emulated AIRGAIT DAQ on a pseudo-terminal.')
    parser.add_argument('--hip-v', type=float, default=2.5, help='hip potentiometer, V')
    parser.add_argument('--knee-v', type=float, default=2.5, help='knee potentiometer, V')
    parser.add_argument('--watchdog-ms', type=int, default=100, help='device watchdog, ms')
    parser.add_argument('--noise-v', type=float, default=0.0, help='reading noise (std), V')
    parser.add_argument(
        '--log',
        default='',
        help='append every output change to this file as "<monotonic s> <source> <6 x mV>"',
    )
    args = parser.parse_args(argv)
    # Firmware answers at once: let the answering thread take the GIL within 0.5 ms.
    sys.setswitchinterval(0.0005)
    stop = threading.Event()
    unplug = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    signal.signal(signal.SIGUSR1, lambda *_: unplug.set())
    log = open(args.log, 'a', encoding='ascii') if args.log else None
    try:
        with DaqEmulator(
            args.hip_v, args.knee_v, watchdog_ms=args.watchdog_ms, noise_v=args.noise_v
        ) as emu:
            print(f'PORT {emu.port}', flush=True)
            written = 0
            last = None
            while not stop.wait(0.002):
                if unplug.is_set() and emu.unplugged_at is None:
                    emu.unplug()
                    print(f'UNPLUGGED {emu.unplugged_at:.6f}', flush=True)
                with emu._lock:
                    new = emu.log[written:]
                written += len(new)
                if log is not None and new:
                    log.writelines(
                        f'{t:.6f} {src} {" ".join(map(str, out))}\n' for t, src, out in new
                    )
                    log.flush()
                if log is None and emu.outputs_mv != last:
                    last = emu.outputs_mv
                    print('outputs mV:', ' '.join(str(v) for v in last), flush=True)
    finally:
        if log is not None:
            log.close()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
