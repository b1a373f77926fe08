"""``serial`` back-end: a microcontroller DAQ speaking the AIRGAIT line protocol over pyserial.

One I/O cycle is two request/reply exchanges: ``R`` (reply ``A``: both ADC channels in
mV and a status word) and ``W`` with the six outputs in mV (reply ``K``).  Each request
carries a sequence number that the reply must echo; replies that fail the checksum or
carry another number are counted and ignored.  An exchange without a valid reply within
``timeout_s`` is lost: the cycle goes on without it (no sample published, or outputs not
confirmed), and ``max_errors`` lost exchanges in a row raise DeviceError.  A port that
disappears (USB unplugged) raises DeviceError at once.  The firmware vents on its own
when no valid ``W`` arrives for its watchdog period (reported at hello), so a host that
dies or a cut cable still ends vented.
"""

import math
import select
import time

from . import protocol
from .base import Device, DeviceError

# The host refuses a DAQ whose own watchdog is slower than this (or disabled): it is the
# last line of defence when the host or the cable fails.
MAX_DEVICE_WATCHDOG_MS = 250


class SerialDaq(Device):
    """Host side of the AIRGAIT DAQ protocol on a serial port.

    Parameters
    ----------
    port : str
        Serial device, e.g. ``/dev/ttyACM0``.
    baudrate : int
        Line rate (USB CDC devices ignore it).
    timeout_s : float
        Longest wait for one reply, s.
    max_errors : int
        Lost exchanges in a row that make the device failed.
    open_timeout_s : float
        Longest wait for the hello reply when opening, s.
    """

    def __init__(
        self,
        port='/dev/ttyACM0',
        baudrate=921600,
        timeout_s=0.005,
        max_errors=3,
        open_timeout_s=0.5,
    ):
        self.port = str(port)
        self.baudrate = int(baudrate)
        self.timeout_s = float(timeout_s)
        self.max_errors = int(max_errors)
        self.open_timeout_s = float(open_timeout_s)
        if not (self.timeout_s > 0.0 and self.max_errors >= 1 and self.open_timeout_s > 0.0):
            raise ValueError('serial: timeout_s and open_timeout_s must be > 0, max_errors >= 1')
        self.description = f'serial {self.port} (AIRGAIT DAQ protocol {protocol.PROTOCOL_VERSION})'
        self.max_output_v = None
        self.device_watchdog_ms = None
        self._ser = None
        self._buf = bytearray()
        self._seq = 0
        self._failures_in_row = 0
        self._watchdog_seen = False
        self._counts = dict.fromkeys(
            (
                'frames_sent',
                'replies_ok',
                'replies_corrupt',
                'replies_stale',
                'exchanges_lost',
                'device_watchdog_vents',
                'write_timeouts',
            ),
            0,
        )

    # -- Device interface --------------------------------------------------------------

    def open(self):
        """Open the port exclusively, greet the DAQ and check what it is."""
        try:
            import serial
        except ImportError as exc:
            raise DeviceError(
                'device serial: pyserial is not installed (pip install pyserial)'
            ) from exc
        self.close()
        try:
            # exclusive: a second process (e.g. hw_calibrate) must not share it.
            self._ser = serial.Serial(
                self.port,
                self.baudrate,
                timeout=0,
                write_timeout=max(self.timeout_s, 0.05),
                exclusive=True,
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(f'serial {self.port}: cannot open ({exc})') from exc
        try:
            self._ser.reset_input_buffer()
            self._buf.clear()
            self._failures_in_row = 0
            reply = None
            deadline = time.monotonic() + self.open_timeout_s
            while reply is None and time.monotonic() < deadline:
                reply = self._exchange(
                    'H', (), 'I', count_loss=False, timeout_s=min(0.1, self.open_timeout_s)
                )
            if reply is None:
                raise DeviceError(
                    f'serial {self.port}: no AIRGAIT DAQ answered the hello '
                    f'within {self.open_timeout_s:g} s (wrong port, or the '
                    'firmware is not running?)'
                )
            version, n_adc, n_out, out_max_mv, adc_max_mv, watchdog_ms = reply
            if version != protocol.PROTOCOL_VERSION:
                raise DeviceError(
                    f'serial {self.port}: DAQ speaks protocol {version}, '
                    f'this host speaks {protocol.PROTOCOL_VERSION}'
                )
            if (n_adc, n_out) != (2, 6):
                raise DeviceError(
                    f'serial {self.port}: DAQ has {n_adc} ADC and {n_out} '
                    'output channels, need 2 and 6'
                )
            if not 0 < watchdog_ms <= MAX_DEVICE_WATCHDOG_MS:
                raise DeviceError(
                    f'serial {self.port}: DAQ watchdog is {watchdog_ms} ms; '
                    f'need 1..{MAX_DEVICE_WATCHDOG_MS} ms (0 = disabled)'
                )
            if out_max_mv <= 0 or adc_max_mv <= 0:
                raise DeviceError(f'serial {self.port}: DAQ reports no output or ADC range')
            self.max_output_v = out_max_mv / 1000.0
            self.adc_max_v = adc_max_mv / 1000.0
            self.device_watchdog_ms = watchdog_ms
        except DeviceError:
            self.close()
            raise
        self._failures_in_row = 0

    def read_joint_volts(self):
        """One ``R``/``A`` exchange; ``None`` if the sample was lost."""
        reply = self._exchange('R', (), 'A')
        if reply is None:
            return None
        hip_mv, knee_mv, status = reply
        self._check_status(status)
        return hip_mv / 1000.0, knee_mv / 1000.0

    def write_outputs(self, outputs_v):
        """One ``W``/``K`` exchange; False if the confirmation was lost."""
        values = tuple(outputs_v)
        if len(values) != 6:
            raise DeviceError(f'serial {self.port}: {len(values)} outputs, expected 6')
        limit_mv = round(self.max_output_v * 1000.0) if self.max_output_v else 0
        fields = []
        for v in values:
            # Last check before the wire: never send what the DAQ cannot output.
            if not math.isfinite(v):
                raise DeviceError(f'serial {self.port}: refusing non-finite output {v!r}')
            mv = round(v * 1000.0)
            if not 0 <= mv <= limit_mv:
                raise DeviceError(
                    f'serial {self.port}: refusing output {v:g} V outside '
                    f'0..{limit_mv / 1000.0:g} V'
                )
            fields.append(mv)
        reply = self._exchange('W', fields, 'K')
        if reply is None:
            return False
        self._check_status(reply[0])
        return True

    def close(self):
        """Close the port (the DAQ's own watchdog vents once frames stop)."""
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except Exception:  # noqa: BLE001 - closing a vanished port may fail; it is closed
                pass

    def watchdog_expired(self):
        """True once after a reply reported that the DAQ vented on its own watchdog."""
        seen, self._watchdog_seen = self._watchdog_seen, False
        return seen

    def stats(self):
        """Frame counters and the DAQ's watchdog period."""
        out = dict(self._counts)
        out['failures_in_row'] = self._failures_in_row
        if self.device_watchdog_ms is not None:
            out['device_watchdog_ms'] = self.device_watchdog_ms
        return out

    # -- protocol ------------------------------------------------------------------------

    def _check_status(self, status):
        if status & protocol.STATUS_DEVICE_WATCHDOG:
            self._counts['device_watchdog_vents'] += 1
            self._watchdog_seen = True
        if status & protocol.STATUS_ADC_FAULT:
            raise DeviceError(f'serial {self.port}: DAQ reports an ADC fault')
        if status & protocol.STATUS_OUTPUT_FAULT:
            raise DeviceError(f'serial {self.port}: DAQ reports an output stage fault')

    def _exchange(self, kind, fields, expect, *, count_loss=True, timeout_s=None):
        """Send one request and return the fields of its reply, or ``None`` if lost."""
        if self._ser is None:
            raise DeviceError(f'serial {self.port}: not open')
        seq = self._seq
        self._seq = (self._seq + 1) % protocol.SEQ_MODULO
        self._send(protocol.encode(kind, seq, fields))
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        why = 'no reply'
        while True:
            line = self._readline(deadline)
            if line is None:
                break
            try:
                got, got_seq, got_fields = protocol.decode(line)
            except protocol.FrameError as exc:
                self._counts['replies_corrupt'] += 1
                why = f'corrupt reply ({exc})'
                continue
            if got_seq != seq:
                # A late answer to an earlier request: using it would mix up cycles.
                self._counts['replies_stale'] += 1
                continue
            if got == 'N':
                code = got_fields[0]
                raise DeviceError(
                    f'serial {self.port}: DAQ refused {kind} frame '
                    f'({protocol.NAK_REASONS.get(code, f"code {code}")})'
                )
            if got != expect:
                self._counts['replies_corrupt'] += 1
                why = f'unexpected {got} reply'
                continue
            self._counts['replies_ok'] += 1
            self._failures_in_row = 0
            return got_fields
        if count_loss:
            self._counts['exchanges_lost'] += 1
            self._failures_in_row += 1
            if self._failures_in_row >= self.max_errors:
                raise DeviceError(
                    f'serial {self.port}: {self._failures_in_row} exchanges in '
                    f'a row without a valid reply (last: {why} to {kind})'
                )
        return None

    def _send(self, frame):
        import serial

        try:
            self._ser.write(frame)
        except serial.SerialTimeoutException:
            # pyserial raises this whenever its write timeout passed by the time os.write
            # returned, even when every byte went out (a descheduled host).  The reply
            # decides: the frame was answered, or the exchange is lost and counted.
            self._counts['write_timeouts'] += 1
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f'serial {self.port}: disconnected ({exc})') from exc
        self._counts['frames_sent'] += 1

    def _readline(self, deadline):
        """Next complete line before ``deadline`` (monotonic s), or ``None``."""
        import serial

        while True:
            end = self._buf.find(b'\n')
            if end >= 0:
                line = bytes(self._buf[: end + 1])
                del self._buf[: end + 1]
                return line
            if len(self._buf) > 4 * protocol.MAX_FRAME_BYTES:
                # Noise without newlines: drop it rather than grow without bound.
                self._buf.clear()
                self._counts['replies_corrupt'] += 1
            # Past the deadline, still take what already arrived: a host thread that was
            # descheduled must not call a reply lost that sits in the kernel's buffer
            # (its sequence number proves it answers this request).
            remaining = max(deadline - time.monotonic(), 0.0)
            try:
                ready, _, _ = select.select([self._ser.fileno()], [], [], remaining)
                if not ready:
                    return None
                # in_waiting may be 0 on a vanished port; read(1) then raises.
                chunk = self._ser.read(max(self._ser.in_waiting, 1))
            except (serial.SerialException, OSError, ValueError) as exc:
                raise DeviceError(f'serial {self.port}: disconnected ({exc})') from exc
            self._buf.extend(chunk)
