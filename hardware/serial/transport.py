"""Bytes in and out of a serial port: pyserial behind a small interface that waits properly.

`serial.serial_for_url` opens any pyserial URL: a device (`/dev/ttyACM0`), a pty path from the
emulator, or `loop://`. Every pyserial or OS failure becomes RigConnectionError.
"""

from __future__ import annotations

import contextlib
import select
import time

import serial

from hardware.errors import RigConnectionError

_POLL_S = 0.0005  # polling step for ports without a file descriptor (loop://)


class Transport:
    """An open serial port, non-blocking underneath; `read` waits with select()."""

    def __init__(self, url: str, *, baudrate: int = 115200, write_timeout_s: float = 0.5) -> None:
        self.url = url
        try:
            self._port = serial.serial_for_url(
                url, baudrate=baudrate, timeout=0, write_timeout=write_timeout_s
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise RigConnectionError(
                f"cannot open serial port {url!r}: {exc}; check the cable and the port name"
            ) from exc
        try:
            self._fd: int | None = self._port.fileno()
        except (AttributeError, OSError, ValueError):
            self._fd = None

    def _lost(self, what: str, exc: BaseException) -> RigConnectionError:
        return RigConnectionError(f"serial port {self.url!r}: {what} failed: {exc}")

    def write(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except (serial.SerialException, OSError) as exc:
            raise self._lost("write", exc) from exc

    def read(self, timeout_s: float) -> bytes:
        """Whatever has arrived, waiting up to `timeout_s` for the first byte (b"" if none)."""
        try:
            n = self._port.in_waiting
            if n:
                return bytes(self._port.read(n))
            if timeout_s <= 0.0:
                return b""
            if self._fd is None:
                return self._poll(timeout_s)
            ready, _, _ = select.select([self._fd], [], [], timeout_s)
            if not ready:
                return b""
            # Readable with nothing to read means the other end hung up: pyserial raises.
            return bytes(self._port.read(max(1, self._port.in_waiting)))
        except (serial.SerialException, OSError) as exc:
            raise self._lost("read", exc) from exc

    def _poll(self, timeout_s: float) -> bytes:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            n = self._port.in_waiting
            if n:
                return bytes(self._port.read(n))
            time.sleep(_POLL_S)
        return b""

    def discard_input(self) -> None:
        """Drop every byte received but not yet read."""
        try:
            self._port.reset_input_buffer()
        except (serial.SerialException, OSError) as exc:
            raise self._lost("flush", exc) from exc

    def close(self) -> None:
        # Closing a port whose device vanished can fail: there is nothing left to release.
        with contextlib.suppress(serial.SerialException, OSError):
            self._port.close()
