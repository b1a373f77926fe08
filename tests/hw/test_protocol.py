"""Framing and checksum of the serial DAQ protocol (no device)."""

import pytest

from airgait_hw.devices import protocol
from airgait_hw.devices.protocol import FrameError, crc16, decode, encode


def _crc_ccitt_false(data):
    """Bitwise CRC-16/CCITT-FALSE, written out independently of binascii."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def test_crc_is_ccitt_false():
    # The catalogue check value of CRC-16/CCITT-FALSE.
    assert crc16(b'123456789') == 0x29B1
    for data in (b'R,0', b'W,65535,0,0,0,0,0,10000', b'A,12,2500,2500,0'):
        assert crc16(data) == _crc_ccitt_false(data)


def test_encode_decode_round_trip_and_layout():
    frame = encode('W', 65535, (0, 1, 22, 333, 4444, 10000))
    assert frame.startswith(b'$W,65535,0,1,22,333,4444,10000*') and frame.endswith(b'\n')
    assert frame[-6:-1] == f'*{_crc_ccitt_false(b"W,65535,0,1,22,333,4444,10000"):04X}'.encode()
    assert decode(frame) == ('W', 65535, (0, 1, 22, 333, 4444, 10000))
    assert decode(frame.rstrip(b'\n') + b'\r\n')[0] == 'W'


@pytest.mark.parametrize(
    'line',
    [
        b'',
        b'garbage\n',
        b'W,1,0,0,0,0,0,0*0000\n',  # no $
        b'$W,1,0,0,0,0,0,0\n',  # no CRC
        b'$A,1,2500,2500,0*ZZZZ\n',  # CRC not hex
        b'$A,1,2500,2500,0*00\n',  # CRC too short
    ],
)
def test_malformed_frames_are_refused(line):
    with pytest.raises(FrameError):
        decode(line)


def test_every_single_character_change_is_detected():
    frame = encode('A', 4321, (2500, 1234, 0)).rstrip(b'\n')
    for i in range(1, len(frame)):
        for replacement in b'0179AF,*$':
            if frame[i] == replacement:
                continue
            bad = frame[:i] + bytes([replacement]) + frame[i + 1 :]
            with pytest.raises(FrameError):
                decode(bad)


def _framed(body):
    return b'$' + body + b'*' + f'{crc16(body):04X}'.encode() + b'\n'


@pytest.mark.parametrize(
    ('body', 'why'),
    [
        (b'W,1,0,0,0,0,0', 'fields'),  # 5 outputs
        (b'W,1,0,0,0,0,0,0,0', 'fields'),  # 7 outputs
        (b'A,1,-5,2500,0', 'bad field'),  # signed
        (b'A,1,2500.5,2500,0', 'bad field'),  # not an integer
        (b'A,1,1234567,2500,0', 'bad field'),  # 7 digits
        (b'A,70000,1,2,0', 'sequence'),
        (b'a,1,1,2,0', 'kind'),
        (b'AB,1,1,2,0', 'kind'),
    ],
)
def test_valid_crc_but_bad_content_is_refused(body, why):
    with pytest.raises(FrameError, match=why):
        decode(_framed(body))


def test_too_long_frame_is_refused():
    body = b'X,1,' + b','.join([b'1'] * 60)
    with pytest.raises(FrameError, match='too long'):
        decode(_framed(body))


def test_encode_refuses_out_of_range_values():
    with pytest.raises(ValueError):
        encode('W', protocol.SEQ_MODULO, ())
    with pytest.raises(ValueError):
        encode('W', 1, (-1,))
    with pytest.raises(ValueError):
        encode('W', 1, (protocol.MAX_FIELD + 1,))
