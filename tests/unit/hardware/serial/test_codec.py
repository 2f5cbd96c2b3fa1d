"""Codec: every message survives encode -> frame -> decode; malformed frames are FrameErrors."""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.errors import FrameError
from hardware.serial.codec import (
    FLAG_PRESSURE,
    MAX_BELLOWS,
    PROTOCOL_VERSION,
    Command,
    CountsCalibration,
    Deframer,
    Fault,
    Heartbeat,
    Hello,
    HelloRequest,
    Message,
    MsgType,
    Sensors,
    Vent,
    cobs_decode,
    cobs_encode,
    crc16_ccitt_false,
    decode_frame,
    decode_message,
    decode_payload,
    encode_frame,
    encode_message,
    encode_payload,
)

i16 = st.integers(-32768, 32767)
f32 = st.floats(width=32, allow_nan=False, allow_infinity=False).filter(lambda v: v != 0.0)
n_bellows = st.integers(1, MAX_BELLOWS)


@st.composite
def calibrations(draw: st.DrawFn, n: int) -> CountsCalibration:
    def vec(elem: st.SearchStrategy[Any]) -> tuple[Any, ...]:
        return tuple(draw(st.lists(elem, min_size=n, max_size=n)))

    return CountsCalibration(
        disp_m_per_count=vec(f32),
        disp_offset_counts=vec(i16),
        force_n_per_count=vec(f32),
        force_offset_counts=vec(i16),
        pressure_pa_per_count=vec(f32),
        pressure_offset_counts=vec(i16),
        command_pa_per_count=draw(f32.filter(lambda v: v > 0)),
    )


@st.composite
def hellos(draw: st.DrawFn) -> Hello:
    n = draw(n_bellows)
    u8, u16 = st.integers(0, 255), st.integers(0, 65535)
    i32 = st.integers(-(2**31), 2**31 - 1)
    return Hello(
        firmware_version=(draw(u8), draw(u8), draw(u8)),
        protocol_version=draw(u8),
        n_bellows=n,
        has_pressure=draw(st.booleans()),
        stream_hz=draw(u16),
        watchdog_ms=draw(u16),
        pressure_min_pa=draw(i32),
        pressure_max_pa=draw(i32),
        calibration=draw(calibrations(n)),
    )


@st.composite
def sensors(draw: st.DrawFn) -> Sensors:
    n = draw(n_bellows)
    counts = st.lists(i16, min_size=n, max_size=n).map(tuple)
    pressure = draw(st.none() | counts)
    flags = draw(st.integers(0, 255)) & ~FLAG_PRESSURE
    flags |= FLAG_PRESSURE if pressure is not None else 0
    return Sensors(draw(st.integers(0, 2**32 - 1)), flags, draw(counts), draw(counts), pressure)


commands = n_bellows.flatmap(lambda n: st.lists(i16, min_size=n, max_size=n)).map(
    lambda v: Command(tuple(v))
)
faults = st.builds(
    Fault, st.integers(0, 255), st.integers(0, 255), st.integers(-(2**31), 2**31 - 1)
)
messages: st.SearchStrategy[Message] = st.one_of(
    st.just(HelloRequest()), st.just(Heartbeat()), st.just(Vent()),
    commands, hellos(), sensors(), faults,
)  # fmt: skip


@given(messages, st.integers(0, 65535))
def test_every_message_round_trips_through_a_frame(msg: Message, seq: int) -> None:
    wire = encode_message(msg, seq)
    assert wire.endswith(b"\x00") and 0 not in wire[:-1]
    header, back = decode_message(wire[:-1])
    assert back == msg
    assert (header.version, header.seq) == (PROTOCOL_VERSION, seq)


@given(messages)
def test_payload_round_trip(msg: Message) -> None:
    frame = encode_message(msg, 0)
    header, _ = decode_frame(frame[:-1])
    assert decode_payload(header.msg_type, encode_payload(msg)) == msg


@given(messages, st.data())
def test_any_single_bit_flip_is_a_frame_error(msg: Message, data: st.DataObject) -> None:
    raw = bytearray(cobs_decode(encode_message(msg, 7)[:-1]))
    bit = data.draw(st.integers(0, 8 * len(raw) - 1))
    raw[bit // 8] ^= 1 << (bit % 8)
    with pytest.raises(FrameError):
        decode_message(cobs_encode(bytes(raw)))


def test_every_truncation_of_a_sensors_frame_is_rejected() -> None:
    wire = encode_message(Sensors(123456, FLAG_PRESSURE, (1, -2, 3, 4, 5), (9,) * 5, (7,) * 5), 3)
    for k in range(len(wire) - 1):
        with pytest.raises(FrameError):
            decode_message(wire[:k])


def test_wrong_version_names_both() -> None:
    wire = encode_message(Heartbeat(), 1, version=PROTOCOL_VERSION + 1)
    with pytest.raises(
        FrameError, match=f"version {PROTOCOL_VERSION + 1}, expected {PROTOCOL_VERSION}"
    ):
        decode_message(wire[:-1])


def test_unknown_type_is_rejected() -> None:
    with pytest.raises(FrameError, match="unknown message type 0x42"):
        decode_message(encode_frame(0x42, 0, b"")[:-1])


def _frame_with_payload(msg_type: MsgType, payload: bytes) -> bytes:
    return encode_frame(msg_type, 0, payload)[:-1]


@pytest.mark.parametrize(
    ("msg_type", "payload", "what"),
    [
        (MsgType.SENSORS, b"\x00" * 5, "SENSORS"),
        (MsgType.SENSORS, struct.pack("<IBB", 0, 0, 5) + b"\x00" * 19, "SENSORS"),
        (MsgType.SENSORS, struct.pack("<IBB", 0, FLAG_PRESSURE, 5) + b"\x00" * 20, "SENSORS"),
        (MsgType.SENSORS, struct.pack("<IBB", 0, 0, 0), "SENSORS"),
        (MsgType.COMMAND, b"\x05" + b"\x00" * 9, "COMMAND"),
        (MsgType.COMMAND, b"", "COMMAND"),
        (MsgType.FAULT, b"\x01\x02", "FAULT"),
        (MsgType.HELLO, b"\x01" * 10, "HELLO"),
        (MsgType.HEARTBEAT, b"\x01", "HEARTBEAT"),
        (MsgType.VENT, b"\x01", "VENT"),
        (MsgType.HELLO_REQUEST, b"\x01", "HELLO_REQUEST"),
    ],
)
def test_wrong_payload_lengths_are_rejected(msg_type: MsgType, payload: bytes, what: str) -> None:
    with pytest.raises(FrameError, match=what):
        decode_message(_frame_with_payload(msg_type, payload))


def test_hello_with_a_zero_scale_is_a_frame_error() -> None:
    good = encode_payload(
        Hello((1, 0, 0), 1, 1, True, 200, 250, -1, 1, CountsCalibration.uniform(1))
    )
    bad = good[:22] + struct.pack("<f", 0.0) + good[26:]
    with pytest.raises(FrameError, match="disp_m_per_count"):
        decode_message(_frame_with_payload(MsgType.HELLO, bad))


def test_crc_is_over_header_and_payload_little_endian() -> None:
    raw = bytes([PROTOCOL_VERSION, MsgType.HEARTBEAT, 0x34, 0x12])
    wire = encode_frame(MsgType.HEARTBEAT, 0x1234, b"")
    assert wire == cobs_encode(raw + struct.pack("<H", crc16_ccitt_false(raw))) + b"\x00"


def test_encoders_refuse_out_of_range_fields() -> None:
    with pytest.raises(ValueError, match="Command"):
        encode_payload(Command((40000,)))
    with pytest.raises(ValueError, match="Command"):
        encode_payload(Command(()))
    with pytest.raises(ValueError, match="Sensors"):
        encode_payload(Sensors(0, 0, (1, 2), (1,), None))


# -- sizes as stated in hardware/PROTOCOL.md ---------------------------------------------------
WIRE_BYTES: dict[str, tuple[Message, int]] = {
    "SENSORS": (Sensors(2**32 - 1, FLAG_PRESSURE, (-1,) * 5, (-1,) * 5, (-1,) * 5), 44),
    "SENSORS without pressure": (Sensors(1, 0, (1,) * 5, (1,) * 5, None), 34),
    "COMMAND": (Command((-1,) * 5), 19),
    "HEARTBEAT": (Heartbeat(), 8),
    "FAULT": (Fault(1, 2, 3), 14),
    "HELLO": (
        Hello((1, 0, 0), 1, 5, True, 200, 250, -80000, 150000, CountsCalibration.uniform(5)),
        120,
    ),
}


@pytest.mark.parametrize("name", WIRE_BYTES)
def test_frame_sizes_match_the_protocol_document(name: str) -> None:
    msg, size = WIRE_BYTES[name]
    assert len(encode_message(msg, 0xFFFF)) == size


def test_a_sense_and_command_cycle_fits_well_over_100_hz_at_115200_baud() -> None:
    bytes_per_s = 115200 / 10  # 8N1
    up, down = WIRE_BYTES["SENSORS"][1], WIRE_BYTES["COMMAND"][1]
    assert bytes_per_s / up == pytest.approx(261.8, abs=0.1)  # full duplex: the uplink limits
    assert bytes_per_s / (up + down) == pytest.approx(182.9, abs=0.1)  # even without overlap
    assert bytes_per_s / (up + down) > 1.5 * 100


# -- deframing ---------------------------------------------------------------------------------
@given(st.lists(messages, min_size=1, max_size=8), st.data())
def test_deframer_recovers_frames_split_anywhere(msgs: list[Message], data: st.DataObject) -> None:
    stream = b"".join(encode_message(m, i) for i, m in enumerate(msgs))
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=10)))
    d = Deframer()
    chunks: list[bytes] = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        chunks += d.feed(stream[a:b])
    assert [decode_message(c)[1] for c in chunks] == msgs


def test_deframer_drops_an_overlong_run_and_resynchronises() -> None:
    d = Deframer(max_len=64)
    good = encode_message(Heartbeat(), 1)
    assert d.feed(b"\x55" * 50) == []
    assert d.feed(b"\x55" * 50) == []  # past max_len: dropped
    assert d.overflows == 1
    out = d.feed(b"\x55" * 10 + b"\x00" + good)
    assert [decode_message(c)[1] for c in out] == [Heartbeat()]


def test_sensors_decode_gives_the_counts_per_bellow() -> None:
    msg = Sensors(7, FLAG_PRESSURE, (1, 2, 3, 4, 5), (10, 20, 30, 40, 50), (-1, -2, -3, -4, -5))
    _, back = decode_message(encode_message(msg, 0)[:-1])
    assert isinstance(back, Sensors)
    assert np.array_equal(back.force_counts, [10, 20, 30, 40, 50])
    assert back.pressure_counts == (-1, -2, -3, -4, -5)
