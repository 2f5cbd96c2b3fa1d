"""The compiled loop that writes CSV rows (numba, `nogil`): see `csv_rows` for the format.

Imported on the first export, not with the server: numba and the loaded kernel add about 150 MB
of resident memory that a server which never exports need not carry. `cache=True` keeps the
compiled loop beside this file, so a process loads it in a fraction of a second.
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64
from numpy.typing import NDArray

from backend.storage.codec import INT64_DIGITS

IntArray = NDArray[np.int64]

_COMMA, _NEWLINE, _MINUS, _POINT, _ZERO = 44, 10, 45, 46, 48
#: "00", "01", .. "99": the two digits of r at 2r, 2r + 1 (half the divisions of one at a time)
_PAIRS = np.frombuffer("".join(f"{r:02d}" for r in range(100)).encode(), np.uint8).copy()


@njit(nogil=True, cache=True, boundscheck=False)
def write_rows(
    k: IntArray,  # (C, n): the integers of decimal columns (a text column's row is unused)
    exponent: IntArray,  # (C,)
    text_of: IntArray,  # (C,): the text column index, or -1 for a decimal column
    text_start: IntArray,  # (T, n + 1): where each row's text starts in text_bytes
    text_bytes: NDArray[np.uint8],
    out: NDArray[np.uint8],
) -> int:
    """Write the rows into out; the number of bytes written. Bounds are not checked: out
    must hold the most a row can take (`csv_rows.csv_rows` sizes it; change both together)."""
    n_columns, n = k.shape
    digits = np.empty(INT64_DIGITS + 1, np.uint8)
    pos = 0
    for i in range(n):
        for j in range(n_columns):
            t = text_of[j]
            if t >= 0:
                for m in range(text_start[t, i], text_start[t, i + 1]):
                    out[pos] = text_bytes[m]
                    pos += 1
            else:
                s = k[j, i]
                e = exponent[j]
                v = uint64(s)
                if s < 0:
                    out[pos] = _MINUS
                    pos += 1
                    v = uint64(-s)  # wraps for -2^63 to the right magnitude
                end = INT64_DIGITS + 1
                w = end  # the digits of v are digits[w:end], most significant first
                while v >= 100:
                    q = v // uint64(100)
                    r = (v - q * uint64(100)) * uint64(2)
                    w -= 2
                    digits[w] = _PAIRS[r]
                    digits[w + 1] = _PAIRS[r + 1]
                    v = q
                if v >= 10:
                    w -= 2
                    digits[w] = _PAIRS[v * uint64(2)]
                    digits[w + 1] = _PAIRS[v * uint64(2) + uint64(1)]
                else:
                    w -= 1
                    digits[w] = _ZERO + v
                places = -e if e < 0 else 0
                whole = end - w - places  # digits before the point
                if whole <= 0:
                    out[pos] = _ZERO
                    pos += 1
                else:
                    for m in range(w, w + whole):
                        out[pos] = digits[m]
                        pos += 1
                if places > 0:
                    out[pos] = _POINT
                    pos += 1
                    for _ in range(-whole if whole < 0 else 0):
                        out[pos] = _ZERO
                        pos += 1
                    for m in range(end - min(places, end - w), end):
                        out[pos] = digits[m]
                        pos += 1
                elif s != 0:
                    for _ in range(e):
                        out[pos] = _ZERO
                        pos += 1
            out[pos] = _COMMA
            pos += 1
        out[pos - 1] = _NEWLINE
    return pos
