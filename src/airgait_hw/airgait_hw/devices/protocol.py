"""The AIRGAIT DAQ line protocol (version 1): framing shared by the host and the emulator.

The full specification, with the firmware's obligations, is in ``src/airgait_hw/README.md``
("Serial DAQ protocol").  In short, every frame is one ASCII line::

    $<K>,<seq>[,<field>...]*<CRC><newline>

* ``K``: one upper-case letter, the frame kind;
* ``seq``: decimal 0..65535; the host numbers its requests, the device echoes the number
  of the request it answers (a reply with another number is stale and ignored);
* fields: unsigned decimal integers (no sign, at most 6 digits);
* ``CRC``: CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of the bytes between ``$`` and
  ``*``, four upper-case hex digits.

Host to device: ``H`` hello, ``R`` read, ``W`` write six outputs (mV).
Device to host: ``I`` identity, ``A`` ADC sample (mV) + status, ``K`` outputs applied +
status, ``N`` request refused + reason code.
"""

import binascii
import re

PROTOCOL_VERSION = 1
SEQ_MODULO = 65536
MAX_FRAME_BYTES = 96
MAX_FIELD = 999999

# Status bits in A and K frames.
STATUS_DEVICE_WATCHDOG = 0x1  # the device vented on its own watchdog since the last report
STATUS_ADC_FAULT = 0x2  # the ADC failed a self-check: readings are invalid
STATUS_OUTPUT_FAULT = 0x4  # an output stage failed a self-check
STATUS_FAULTS = STATUS_ADC_FAULT | STATUS_OUTPUT_FAULT

# Reason codes of N frames.
NAK_REASONS = {1: 'wrong number of fields', 2: 'output out of range', 3: 'unknown frame kind'}

# Number of fields per frame kind (what decode enforces).
FIELDS = {'H': 0, 'R': 0, 'W': 6, 'I': 6, 'A': 3, 'K': 1, 'N': 1}

_FIELD = re.compile(rb'[0-9]{1,6}\Z')
_KIND = re.compile(rb'[A-Z]\Z')
_CRC = re.compile(rb'[0-9A-F]{4}\Z')


class FrameError(ValueError):
    """A line that is not a valid frame (bad framing, checksum, kind or field)."""


def crc16(data):
    """CRC-16/CCITT-FALSE of ``data`` (bytes)."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode(kind, seq, fields=()):
    """One frame as bytes, newline included."""
    if not (0 <= seq < SEQ_MODULO):
        raise ValueError(f'seq {seq} out of range')
    parts = [kind, str(int(seq))]
    for value in fields:
        value = int(value)
        if not 0 <= value <= MAX_FIELD:
            raise ValueError(f'field {value} out of range 0..{MAX_FIELD}')
        parts.append(str(value))
    body = ','.join(parts).encode('ascii')
    return b'$' + body + b'*' + f'{crc16(body):04X}'.encode('ascii') + b'\n'


def decode(line, known=FIELDS):
    """Parse one line (with or without its newline) into ``(kind, seq, fields)``.

    Raises
    ------
    FrameError
        For anything but a well-formed frame of a known kind with the right field count.
    """
    line = line.rstrip(b'\n').rstrip(b'\r')
    if len(line) > MAX_FRAME_BYTES:
        raise FrameError('frame too long')
    if not line.startswith(b'$') or len(line) < 8 or line[-5:-4] != b'*':
        raise FrameError('bad framing')
    body, crc = line[1:-5], line[-4:]
    if not _CRC.match(crc) or int(crc, 16) != crc16(body):
        raise FrameError('checksum mismatch')
    parts = body.split(b',')
    if len(parts) < 2 or not _KIND.match(parts[0]):
        raise FrameError('bad frame kind')
    kind = parts[0].decode('ascii')
    if not all(_FIELD.match(p) for p in parts[1:]):
        raise FrameError('bad field')
    seq = int(parts[1])
    if seq >= SEQ_MODULO:
        raise FrameError('sequence number out of range')
    fields = tuple(int(p) for p in parts[2:])
    if kind in known and len(fields) != known[kind]:
        raise FrameError(f'{kind} frame with {len(fields)} fields, expected {known[kind]}')
    return kind, seq, fields
