"""Splitting a serial byte stream into frames at the 0x00 delimiter (stateful, no I/O)."""

from __future__ import annotations


class Deframer:
    """Splits a byte stream into chunks at 0x00 delimiters (stateful, but no I/O).

    A run longer than `max_len` without a delimiter is dropped whole and counted in `overflows`.
    """

    def __init__(self, max_len: int = 512) -> None:
        self.max_len = max_len
        self.overflows = 0
        self._buf = bytearray()
        self._skipping = False

    def reset(self) -> None:
        self._buf.clear()
        self._skipping = False

    def feed(self, data: bytes) -> list[bytes]:
        """Complete chunks in `data` (delimiters removed, empty chunks skipped)."""
        self._buf += data
        if 0 not in data:
            self._check_overflow()
            return []
        *parts, tail = self._buf.split(b"\x00")
        self._buf = bytearray(tail)
        if self._skipping:
            parts = parts[1:]  # the end of the run that overflowed
            self._skipping = False
        self._check_overflow()
        return [bytes(p) for p in parts if p]

    def _check_overflow(self) -> None:
        if len(self._buf) > self.max_len:
            self._buf.clear()
            self._skipping = True
            self.overflows += 1
