"""Helpers of the hardware-in-the-loop tests: the harness's events, and a host end of the line
without SerialRig.

Every time in the harness's events (`t_s`) is simulated time, the AVR's own clock: intervals
measured from them do not depend on how loaded the machine running the tests is.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import serial

from hardware.errors import FrameError
from hardware.firmware.host.hil import HilProcess
from hardware.serial.codec import Deframer, Message, decode_message, encode_message

StartHil = Callable[..., HilProcess]


def times(proc: HilProcess, name: str, **match: str) -> list[float]:
    """Simulated times (s) of the `name` events whose fields equal `match`."""
    return [
        float(f["t_s"])
        for f in proc.event_fields(name)
        if all(f.get(k) == v for k, v in match.items())
    ]


def first_after(ts: list[float], t0: float) -> float:
    later = [t for t in ts if t > t0]
    assert later, f"nothing after t_s={t0}"
    return later[0]


class RawHost:
    """The host end of the line by hand: frames out, every frame in with its host time."""

    def __init__(self, port: str) -> None:
        self._port = serial.serial_for_url(port, baudrate=115200, timeout=0.005)
        self._deframer = Deframer()
        self._seq = 0
        self.frames: list[tuple[float, Message]] = []

    def send(self, msg: Message) -> None:
        self._port.write(encode_message(msg, self._seq))
        self._seq += 1

    def pump(
        self, seconds: float, *, every_s: float | None = None, msg: Message | None = None
    ) -> None:
        """Reads for `seconds`, sending `msg` every `every_s` meanwhile if given."""
        end = time.monotonic() + seconds
        next_send = time.monotonic()
        while (now := time.monotonic()) < end:
            if msg is not None and every_s is not None and now >= next_send:
                self.send(msg)
                next_send += every_s
            for chunk in self._deframer.feed(self._port.read(4096)):
                with contextlib.suppress(FrameError):  # a frame cut by a reset or our start
                    self.frames.append((time.monotonic(), decode_message(chunk)[1]))

    def of_type(self, cls: type) -> list[Message]:
        return [m for _, m in self.frames if isinstance(m, cls)]

    def close(self) -> None:
        self._port.close()

    def __enter__(self) -> RawHost:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
