"""CRC-16/CCITT-FALSE and COBS against published vectors and independent references."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.errors import FrameError
from hardware.serial.cobs import cobs_decode, cobs_encode
from hardware.serial.crc import crc16_ccitt_false


def crc16_bitwise(data: bytes) -> int:
    """Textbook MSB-first CRC: poly 0x1021, init 0xFFFF, no reflection, xorout 0."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def test_crc_check_value() -> None:
    assert crc16_ccitt_false(b"123456789") == 0x29B1


def test_crc_of_nothing_is_the_init_value() -> None:
    assert crc16_ccitt_false(b"") == 0xFFFF


@given(st.binary(max_size=300))
def test_crc_matches_bitwise_reference(data: bytes) -> None:
    assert crc16_ccitt_false(data) == crc16_bitwise(data)


@given(st.binary(min_size=1, max_size=64), st.data())
def test_crc_catches_every_single_bit_error(data: bytes, draw: st.DataObject) -> None:
    bit = draw.draw(st.integers(0, 8 * len(data) - 1))
    flipped = bytearray(data)
    flipped[bit // 8] ^= 1 << (bit % 8)
    assert crc16_ccitt_false(bytes(flipped)) != crc16_ccitt_false(data)


def _run(a: int, b: int) -> bytes:
    return bytes(range(a, b + 1))


# Wikipedia "Consistent Overhead Byte Stuffing", encoding examples 1-11 (delimiter removed).
COBS_VECTORS = [
    (b"\x00", b"\x01\x01"),
    (b"\x00\x00", b"\x01\x01\x01"),
    (b"\x00\x11\x00", b"\x01\x02\x11\x01"),
    (b"\x11\x22\x00\x33", b"\x03\x11\x22\x02\x33"),
    (b"\x11\x22\x33\x44", b"\x05\x11\x22\x33\x44"),
    (b"\x11\x00\x00\x00", b"\x02\x11\x01\x01\x01"),
    (_run(1, 254), b"\xff" + _run(1, 254)),
    (b"\x00" + _run(1, 254), b"\x01\xff" + _run(1, 254)),
    (_run(1, 255), b"\xff" + _run(1, 254) + b"\x02\xff"),
    (_run(2, 255) + b"\x00", b"\xff" + _run(2, 255) + b"\x01\x01"),
    (_run(3, 255) + b"\x00\x01", b"\xfe" + _run(3, 255) + b"\x02\x01"),
]


@pytest.mark.parametrize(("raw", "encoded"), COBS_VECTORS)
def test_cobs_known_vectors(raw: bytes, encoded: bytes) -> None:
    assert cobs_encode(raw) == encoded
    assert cobs_decode(encoded) == raw


def test_cobs_empty_input_is_one_code_byte() -> None:
    assert cobs_encode(b"") == b"\x01"
    assert cobs_decode(b"\x01") == b""


@given(st.binary(max_size=1200))
def test_cobs_round_trip_has_no_zero_and_bounded_overhead(data: bytes) -> None:
    enc = cobs_encode(data)
    assert 0 not in enc
    assert len(data) < len(enc) <= len(data) + max(1, math.ceil(len(data) / 254))
    assert cobs_decode(enc) == data


@given(st.binary(min_size=1, max_size=40).filter(lambda b: 0 not in b))
def test_cobs_zero_heavy_data(nonzero: bytes) -> None:
    data = b"\x00".join([nonzero, b"", nonzero, b""])
    assert cobs_decode(cobs_encode(data)) == data


def test_cobs_rejects_a_code_past_the_end() -> None:
    with pytest.raises(FrameError, match="past the frame end"):
        cobs_decode(b"\x05\x11\x22")


def test_cobs_rejects_a_zero_inside() -> None:
    with pytest.raises(FrameError, match="zero byte"):
        cobs_decode(b"\x03\x11\x00")
    with pytest.raises(FrameError, match="zero byte"):
        cobs_decode(b"\x00\x01")
