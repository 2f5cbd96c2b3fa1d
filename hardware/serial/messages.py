"""Messages of the Antrum wire protocol (hardware/PROTOCOL.md) as frozen dataclasses."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from hardware.serial.calibration import CountsCalibration

PROTOCOL_VERSION = 1
MAX_BELLOWS = 8
NO_BELLOW = 0xFF
FLAG_PRESSURE = 0x01  # a pressure block follows displacement/force
FLAG_VENTED = 0x02  # no set-point active (boot, VENT, or a fault)
FLAG_FAULT = 0x04  # a fault vented the rig since the last COMMAND


class MsgType(IntEnum):
    HELLO_REQUEST = 0x01  # host -> device
    COMMAND = 0x02
    HEARTBEAT = 0x03
    VENT = 0x04
    HELLO = 0x81  # device -> host
    SENSORS = 0x82
    FAULT = 0x83


class FaultCode(IntEnum):
    WATCHDOG = 1
    FORCE_LIMIT = 2
    PRESSURE_CLAMPED = 3
    BAD_FRAME = 4
    SENSOR = 5


@dataclass(frozen=True, slots=True)
class Header:
    version: int
    msg_type: int
    seq: int


@dataclass(frozen=True, slots=True)
class HelloRequest:
    """Host asks for HELLO; the device vents and starts streaming SENSORS."""


@dataclass(frozen=True, slots=True)
class Heartbeat:
    """Host is alive: feeds the firmware watchdog."""


@dataclass(frozen=True, slots=True)
class Vent:
    """Host asks the device to vent every bellow now."""


@dataclass(frozen=True, slots=True)
class Command:
    """Pressure set-point of every bellow, in command counts (int16; see CountsCalibration)."""

    pressure_counts: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class Hello:
    """What the device is: versions, bellow count, limits, stream rate and calibration."""

    firmware_version: tuple[int, int, int]
    protocol_version: int
    n_bellows: int
    has_pressure: bool
    stream_hz: int
    watchdog_ms: int
    pressure_min_pa: int
    pressure_max_pa: int
    calibration: CountsCalibration

    @property
    def firmware_version_str(self) -> str:
        return ".".join(str(v) for v in self.firmware_version)


@dataclass(frozen=True, slots=True)
class Sensors:
    """One sample: device time (us, wraps at 2^32), flags and raw counts of every bellow."""

    t_us: int
    flags: int
    disp_counts: tuple[int, ...]
    force_counts: tuple[int, ...]
    pressure_counts: tuple[int, ...] | None = None


@dataclass(frozen=True, slots=True)
class Fault:
    """Device fault report: a FaultCode, the bellow (NO_BELLOW if none) and a detail value."""

    code: int
    bellow: int
    value: int


Message = HelloRequest | Heartbeat | Vent | Command | Hello | Sensors | Fault
