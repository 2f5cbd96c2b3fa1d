"""Consistent Overhead Byte Stuffing (Cheshire & Baker, 1999).

COBS rewrites a frame so it holds no 0x00 byte, which then delimits frames on the wire. Each run
of up to 254 non-zero bytes is preceded by a code byte `len(run) + 1`; a code below 0xFF stands
for the run followed by a 0x00 (dropped after the last run). Overhead: one byte per started 254
bytes, so a frame of n <= 254 bytes grows to n + 1, plus the delimiter.
"""

from __future__ import annotations

from hardware.errors import FrameError

_MAX_RUN = 254


def cobs_encode(data: bytes | bytearray) -> bytes:
    """COBS-encode `data` (the 0x00 delimiter is not appended). Canonical: a final run of
    exactly k*254 bytes gets no trailing code byte, as in the reference encoder."""
    out = bytearray()
    chunks = bytes(data).split(b"\x00")
    last = len(chunks) - 1
    for index, chunk in enumerate(chunks):
        start = 0
        while len(chunk) - start >= _MAX_RUN:
            out.append(0xFF)
            out += chunk[start : start + _MAX_RUN]
            start += _MAX_RUN
        rest = chunk[start:]
        if index == last and not rest and chunk:
            break  # the final run filled its last block exactly
        out.append(len(rest) + 1)
        out += rest
    return bytes(out)


def cobs_decode(data: bytes | bytearray) -> bytes:
    """Decode one COBS frame (delimiter removed); FrameError says what is malformed."""
    out = bytearray()
    n = len(data)
    i = 0
    while i < n:
        code = data[i]
        if code == 0:
            raise FrameError(f"COBS: zero byte at offset {i} inside a frame")
        end = i + code
        if end > n:
            raise FrameError(f"COBS: code {code} at offset {i} runs past the frame end ({n} bytes)")
        block = data[i + 1 : end]
        if 0 in block:
            raise FrameError(f"COBS: zero byte inside the block at offset {i}")
        out += block
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)
