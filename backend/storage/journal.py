"""The append-only journal beside the database: what the writer could not store yet.

When SQLite refuses a write (locked by another process, disk full, read-only files, an I/O
error), the sample writer appends the operation here instead, in order, and replays the file
into the database once it accepts writes again (no restart needed; a server start replays what
a previous one left). File `<database>.journal`; how far replay got is kept in
`<database>.journal.done` (one number, replaced atomically after every record applied), so a
server killed during a replay does not apply a record twice, except the one in flight.

Record: magic b"AJ01", payload length (u32 LE), CRC-32 of the payload (u32 LE), then the
payload: a JSON header's length (u32 LE), the header (UTF-8), and for samples the batch as
float64 little-endian bytes, shape in the header. A torn last record (a crash mid-append, or a
full disk) fails its length or CRC check: reading stops there and says so. An append that fails
is cut back to the previous end, so later records stay aligned.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

MAGIC = b"AJ01"
_HEAD = struct.Struct("<4sII")
_LEN = struct.Struct("<I")


def encode_record(header: dict[str, Any], batch: np.ndarray | None = None) -> bytes:
    """One record's bytes (the module docstring's layout)."""
    if batch is not None:
        header = {**header, "shape": list(batch.shape)}
    head = json.dumps(header, allow_nan=False, separators=(",", ":")).encode()
    body = b"" if batch is None else np.ascontiguousarray(batch, dtype="<f8").tobytes()
    payload = _LEN.pack(len(head)) + head + body
    return _HEAD.pack(MAGIC, len(payload), zlib.crc32(payload)) + payload


def decode_payload(payload: bytes) -> tuple[dict[str, Any], np.ndarray | None]:
    (n,) = _LEN.unpack_from(payload)
    header = json.loads(payload[_LEN.size : _LEN.size + n])
    shape = header.get("shape")
    if shape is None:
        return header, None
    body = payload[_LEN.size + n :]
    return header, np.frombuffer(body, dtype="<f8").reshape(shape).astype(np.float64)


class Journal:
    """`append(header, batch)` raises OSError when the file cannot be written; `pending()`
    is True while records wait for replay; `records()` yields (end offset, header, batch)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.done_path = path.with_name(path.name + ".done")
        self.torn = 0  # torn records found while reading (bytes after them are unreadable)

    def size(self) -> int:
        try:
            return self.path.stat().st_size
        except FileNotFoundError:
            return 0

    def done_offset(self) -> int:
        try:
            return int(self.done_path.read_text().strip() or 0)
        except (FileNotFoundError, ValueError):
            return 0

    def pending(self) -> bool:
        return self.size() > self.done_offset()

    def append(self, header: dict[str, Any], batch: np.ndarray | None = None) -> None:
        record = encode_record(header, batch)
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            start = os.fstat(fd).st_size
            try:
                written = os.write(fd, record)
                if written != len(record):
                    raise OSError(f"short write to the journal ({written} of {len(record)} B)")
            except OSError:
                with contextlib.suppress(OSError):
                    os.ftruncate(fd, start)
                raise
        finally:
            os.close(fd)

    def records(self) -> Iterator[tuple[int, dict[str, Any], np.ndarray | None]]:
        """Records after the replayed offset, in order: (offset after it, header, batch)."""
        offset = self.done_offset()
        try:
            data = self.path.read_bytes()
        except FileNotFoundError:
            return
        while offset < len(data):
            if offset + _HEAD.size > len(data):
                self._torn(offset, "short header")
                return
            magic, n, crc = _HEAD.unpack_from(data, offset)
            payload = data[offset + _HEAD.size : offset + _HEAD.size + n]
            if magic != MAGIC or len(payload) != n or zlib.crc32(payload) != crc:
                self._torn(offset, "bad magic, length or CRC")
                return
            offset += _HEAD.size + n
            header, batch = decode_payload(payload)
            yield offset, header, batch

    def _torn(self, offset: int, why: str) -> None:
        self.torn += 1
        log.error(
            "journal %s: unreadable record at byte %d (%s); the rest is lost",
            self.path,
            offset,
            why,
        )

    def mark_done(self, offset: int) -> None:
        tmp = self.done_path.with_name(self.done_path.name + ".tmp")
        tmp.write_text(str(offset))
        os.replace(tmp, self.done_path)

    def reset(self) -> None:
        """Everything was replayed: start an empty journal."""
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        with contextlib.suppress(FileNotFoundError):
            self.done_path.unlink()
