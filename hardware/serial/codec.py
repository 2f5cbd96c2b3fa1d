"""The Antrum wire protocol as pure functions (no I/O); hardware/PROTOCOL.md is the reference.

Frame on the wire: COBS(header | payload | crc16) 0x00, integers little-endian.
header = version u8, type u8, seq u16; crc16 = CRC-16/CCITT-FALSE over header and payload.
`encode_<msg>` / `decode_<msg>` turn one message into its payload and back;
`encode_message` / `decode_message` add and check the frame around it.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from functools import lru_cache

from hardware.errors import FrameError
from hardware.serial.calibration import CountsCalibration
from hardware.serial.cobs import cobs_decode, cobs_encode
from hardware.serial.crc import crc16_ccitt_false
from hardware.serial.deframer import Deframer
from hardware.serial.messages import (
    FLAG_FAULT,
    FLAG_PRESSURE,
    FLAG_VENTED,
    MAX_BELLOWS,
    NO_BELLOW,
    PROTOCOL_VERSION,
    Command,
    Fault,
    FaultCode,
    Header,
    Heartbeat,
    Hello,
    HelloRequest,
    Message,
    MsgType,
    Sensors,
    Vent,
)

__all__ = [
    "FLAG_FAULT",
    "FLAG_PRESSURE",
    "FLAG_VENTED",
    "MAX_BELLOWS",
    "NO_BELLOW",
    "PROTOCOL_VERSION",
    "Command",
    "CountsCalibration",
    "Deframer",
    "Fault",
    "FaultCode",
    "Header",
    "Heartbeat",
    "Hello",
    "HelloRequest",
    "Message",
    "MsgType",
    "Sensors",
    "Vent",
    "cobs_decode",
    "cobs_encode",
    "crc16_ccitt_false",
    "decode_command",
    "decode_fault",
    "decode_frame",
    "decode_hello",
    "decode_message",
    "decode_payload",
    "decode_sensors",
    "encode_command",
    "encode_fault",
    "encode_frame",
    "encode_hello",
    "encode_message",
    "encode_payload",
    "encode_sensors",
]

_HEADER = struct.Struct("<BBH")
_CRC = struct.Struct("<H")
_HELLO_FIXED = struct.Struct("<BBBBBBHHiif")
_HELLO_BELLOW = struct.Struct("<fhfhfh")
_SENSORS_HEAD = struct.Struct("<IBB")
_FAULT = struct.Struct("<BBi")


def _pack(st: struct.Struct, what: str, *values: object) -> bytes:
    try:
        return st.pack(*values)
    except struct.error as exc:
        raise ValueError(f"{what}: a field is out of range ({exc})") from exc


# -- payloads ---------------------------------------------------------------------------------
def encode_command(msg: Command) -> bytes:
    n = len(msg.pressure_counts)
    if not 1 <= n <= MAX_BELLOWS:
        raise ValueError(f"Command.pressure_counts: 1..{MAX_BELLOWS} bellows, found {n}")
    return _pack(struct.Struct(f"<B{n}h"), "Command", n, *msg.pressure_counts)


def decode_command(payload: bytes) -> Command:
    if not payload or len(payload) != 1 + 2 * payload[0] or payload[0] > MAX_BELLOWS:
        raise FrameError(f"COMMAND: payload of {len(payload)} bytes does not match its count")
    n = payload[0]
    return Command(struct.unpack_from(f"<{n}h", payload, 1))


def encode_hello(msg: Hello) -> bytes:
    cal = msg.calibration
    if cal.n_bellows != msg.n_bellows:
        raise ValueError(
            f"Hello: calibration has {cal.n_bellows} bellows, n_bellows={msg.n_bellows}"
        )
    flags = FLAG_PRESSURE if msg.has_pressure else 0
    out = [
        _pack(
            _HELLO_FIXED,
            "Hello",
            *msg.firmware_version,
            msg.protocol_version,
            msg.n_bellows,
            flags,
            msg.stream_hz,
            msg.watchdog_ms,
            msg.pressure_min_pa,
            msg.pressure_max_pa,
            cal.command_pa_per_count,
        ),
    ]
    for i in range(msg.n_bellows):
        out.append(
            _pack(
                _HELLO_BELLOW,
                "Hello calibration",
                cal.disp_m_per_count[i],
                cal.disp_offset_counts[i],
                cal.force_n_per_count[i],
                cal.force_offset_counts[i],
                cal.pressure_pa_per_count[i],
                cal.pressure_offset_counts[i],
            )
        )
    return b"".join(out)


def decode_hello(payload: bytes) -> Hello:
    if len(payload) < _HELLO_FIXED.size:
        raise FrameError(f"HELLO: payload of {len(payload)} bytes, need >= {_HELLO_FIXED.size}")
    (major, minor, patch, proto, n, flags, stream_hz, watchdog_ms, p_min, p_max, cmd_scale) = (
        _HELLO_FIXED.unpack_from(payload)
    )
    need = _HELLO_FIXED.size + n * _HELLO_BELLOW.size
    if not 1 <= n <= MAX_BELLOWS or len(payload) != need:
        raise FrameError(f"HELLO: {n} bellows need {need} bytes, payload has {len(payload)}")
    rows = [
        _HELLO_BELLOW.unpack_from(payload, _HELLO_FIXED.size + i * _HELLO_BELLOW.size)
        for i in range(n)
    ]
    cols = list(zip(*rows, strict=True))
    try:
        cal = CountsCalibration(
            disp_m_per_count=cols[0],
            disp_offset_counts=cols[1],
            force_n_per_count=cols[2],
            force_offset_counts=cols[3],
            pressure_pa_per_count=cols[4],
            pressure_offset_counts=cols[5],
            command_pa_per_count=cmd_scale,
        )
    except ValueError as exc:
        raise FrameError(f"HELLO: invalid calibration: {exc}") from exc
    return Hello(
        (major, minor, patch),
        proto,
        n,
        bool(flags & FLAG_PRESSURE),
        stream_hz,
        watchdog_ms,
        p_min,
        p_max,
        cal,
    )


@lru_cache(maxsize=32)
def _sensors_body(n: int, with_pressure: bool) -> struct.Struct:
    return struct.Struct(f"<{(3 if with_pressure else 2) * n}h")


def encode_sensors(msg: Sensors) -> bytes:
    n = len(msg.disp_counts)
    p = msg.pressure_counts
    if not 1 <= n <= MAX_BELLOWS or len(msg.force_counts) != n or (p is not None and len(p) != n):
        raise ValueError(
            f"Sensors: disp, force and pressure need the same 1..{MAX_BELLOWS} bellows"
        )
    flags = (msg.flags & ~FLAG_PRESSURE & 0xFF) | (FLAG_PRESSURE if p is not None else 0)
    body = [v for pair in zip(msg.disp_counts, msg.force_counts, strict=True) for v in pair]
    if p is not None:
        body += p
    head = _pack(_SENSORS_HEAD, "Sensors", msg.t_us, flags, n)
    return head + _pack(_sensors_body(n, p is not None), "Sensors counts", *body)


def decode_sensors(payload: bytes) -> Sensors:
    if len(payload) < _SENSORS_HEAD.size:
        raise FrameError(f"SENSORS: payload of {len(payload)} bytes, need >= {_SENSORS_HEAD.size}")
    t_us, flags, n = _SENSORS_HEAD.unpack_from(payload)
    with_pressure = bool(flags & FLAG_PRESSURE)
    body = _sensors_body(n, with_pressure)
    if not 1 <= n <= MAX_BELLOWS or len(payload) != _SENSORS_HEAD.size + body.size:
        raise FrameError(
            f"SENSORS: {n} bellows{' with pressure' if with_pressure else ''} need "
            f"{_SENSORS_HEAD.size + body.size} bytes, payload has {len(payload)}"
        )
    v = body.unpack_from(payload, _SENSORS_HEAD.size)
    pressure = v[2 * n :] if with_pressure else None
    return Sensors(t_us, flags, v[0 : 2 * n : 2], v[1 : 2 * n : 2], pressure)


def encode_fault(msg: Fault) -> bytes:
    return _pack(_FAULT, "Fault", msg.code, msg.bellow, msg.value)


def decode_fault(payload: bytes) -> Fault:
    if len(payload) != _FAULT.size:
        raise FrameError(f"FAULT: payload of {len(payload)} bytes, need {_FAULT.size}")
    return Fault(*_FAULT.unpack(payload))


def _empty(name: str, cls: type[HelloRequest | Heartbeat | Vent]) -> Callable[[bytes], Message]:
    def decode(payload: bytes) -> Message:
        if payload:
            raise FrameError(f"{name}: expected an empty payload, found {len(payload)} bytes")
        return cls()

    return decode


_TYPE_OF: dict[type, MsgType] = {
    HelloRequest: MsgType.HELLO_REQUEST,
    Command: MsgType.COMMAND,
    Heartbeat: MsgType.HEARTBEAT,
    Vent: MsgType.VENT,
    Hello: MsgType.HELLO,
    Sensors: MsgType.SENSORS,
    Fault: MsgType.FAULT,
}
_DECODERS: dict[int, Callable[[bytes], Message]] = {
    MsgType.HELLO_REQUEST: _empty("HELLO_REQUEST", HelloRequest),
    MsgType.COMMAND: decode_command,
    MsgType.HEARTBEAT: _empty("HEARTBEAT", Heartbeat),
    MsgType.VENT: _empty("VENT", Vent),
    MsgType.HELLO: decode_hello,
    MsgType.SENSORS: decode_sensors,
    MsgType.FAULT: decode_fault,
}


def encode_payload(msg: Message) -> bytes:
    """The payload bytes of any message."""
    if isinstance(msg, Command):
        return encode_command(msg)
    if isinstance(msg, Hello):
        return encode_hello(msg)
    if isinstance(msg, Sensors):
        return encode_sensors(msg)
    if isinstance(msg, Fault):
        return encode_fault(msg)
    return b""


def decode_payload(msg_type: int, payload: bytes) -> Message:
    decoder = _DECODERS.get(msg_type)
    if decoder is None:
        raise FrameError(f"unknown message type 0x{msg_type:02X}")
    return decoder(payload)


# -- frames -----------------------------------------------------------------------------------
def encode_frame(msg_type: int, seq: int, payload: bytes, version: int = PROTOCOL_VERSION) -> bytes:
    """Wire bytes of one frame: COBS(header | payload | crc16) followed by the 0x00 delimiter."""
    raw = _pack(_HEADER, "header", version, msg_type, seq & 0xFFFF) + payload
    return cobs_encode(raw + _CRC.pack(crc16_ccitt_false(raw))) + b"\x00"


def decode_frame(chunk: bytes) -> tuple[Header, bytes]:
    """Header and payload of one received chunk (bytes between delimiters).

    Checks COBS, length and CRC; the protocol version is the caller's to check.
    """
    raw = cobs_decode(chunk)
    if len(raw) < _HEADER.size + _CRC.size:
        raise FrameError(f"frame of {len(raw)} bytes is shorter than header + CRC (6)")
    (got,) = _CRC.unpack_from(raw, len(raw) - _CRC.size)
    want = crc16_ccitt_false(raw[: -_CRC.size])
    if got != want:
        raise FrameError(f"CRC mismatch: frame says 0x{got:04X}, bytes give 0x{want:04X}")
    return Header(*_HEADER.unpack_from(raw)), raw[_HEADER.size : -_CRC.size]


def encode_message(msg: Message, seq: int, version: int = PROTOCOL_VERSION) -> bytes:
    return encode_frame(_TYPE_OF[type(msg)], seq, encode_payload(msg), version)


def decode_message(chunk: bytes, version: int = PROTOCOL_VERSION) -> tuple[Header, Message]:
    """Header and message of one chunk; FrameError if malformed or of another version."""
    header, payload = decode_frame(chunk)
    if header.version != version:
        raise FrameError(f"frame has protocol version {header.version}, expected {version}")
    return header, decode_payload(header.msg_type, payload)
