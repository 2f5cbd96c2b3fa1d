"""One signal of one block of contiguous steps <-> one compact blob.

A block's signal is an (n, c) float64 array (c = 1 for t_s, 5 for a bellow field) of the steps
start_step .. start_step + n − 1. Each column is kept as one of (see `layout` for the
precision this gives):

- TIME_GRID: t = step · dt bit for bit (the loop's clock); only dt is stored;
- DECIMAL: integers k standing for the decimal number k · 10^e, decoded as the float64 nearest
  to it (k / 10^−e, one correctly rounded division, or k · 10^e for e >= 0), so a value prints
  as the short decimal it is and text round-trips it exactly. e is the coarsest grid the signal
  allows on which every value of the column sits (within one ulp: a rig's k × lsb may be an ulp
  off the decimal), or else its floor grid, where |stored − value| <= 10^e / 2;
- RAW: the float64 bits (a non-finite value, or one too large for the grid's integers).

That is a PACKED blob, what a sealed block holds. A batch not yet sealed into a block is kept
PLAIN: its float64 values row after row, exactly as they came (backend/storage/blocks.py);
readers see them as the sealed block will hold them (`as_sealed`).

The integers of every stored column are then delta coded: kept as they are (order 0), as
x[i] − x[i−1] (order 1) or as its second difference (order 2), whichever has the smallest sum of
|residual| (a smooth reference becomes near zero, sensor noise stays small); zig-zag mapped
(0, −1, 1, −2 -> 0, 1, 2, 3); cut to the narrowest of 1, 2, 4, 8 bytes that holds the largest;
split into byte planes (every low byte, then every next byte ...) so the mostly-zero high bytes
form long runs; and compressed with zlib. The arithmetic runs on (column, step) arrays so each
column's steps are contiguous.
"""

from __future__ import annotations

import struct
import zlib
from functools import cache
from typing import Final

import numpy as np
from numpy.typing import NDArray

from backend.storage.layout import Precision

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

PACKED, PLAIN = 1, 2  # the blob's first byte: its format
RAW, DECIMAL, TIME_GRID = 0, 1, 2
ZLIB_LEVEL: Final = 6  # a block is packed once, so the slower, denser level is worth it
_HEAD = struct.Struct("<BBIB")  # format, columns, rows, bytes per residual (PLAIN: 8)
_COLUMN = struct.Struct("<BbBqqd")  # mode, exponent, order, x[0], x[1] − x[0], dt
_GRID_LIMIT = 2.0**52  # |k| below this: k and its float product are exact integers
_WIDTHS = (1, 2, 4, 8)

#: The most decimal digits of a decoded integer k (|k| < 2^63): what a CSV field of one takes.
INT64_DIGITS: Final = 19


class BlobError(ValueError):
    """A stored blob that this version cannot read (corrupt, or written by a newer version)."""


@cache
def _power(n: int) -> float:
    """10^n, n >= 0, as a float: exact up to 10^22."""
    return float(10**n)


def _time_grid_dt(t: FloatArray, start_step: int) -> float | None:
    """dt with (start_step + i) · dt == t[i] for every i, bit for bit, or None."""
    steps = np.arange(start_step, start_step + t.size, dtype=np.float64)
    if steps[-1] == 0:
        return 0.0 if t[-1] == 0 else None
    guess = float(t[-1] / steps[-1])
    for dt in (guess, np.nextafter(guess, np.inf), np.nextafter(guess, -np.inf)):
        if np.array_equal(steps * dt, t):
            return float(dt)
    return None


def _grid(x: FloatArray, exponent: int) -> tuple[FloatArray, FloatArray]:
    """(k, decoded) of values x on the grid 10^exponent: the nearest integers and the floats
    they decode to (the nearest float64 to k · 10^exponent)."""
    if exponent < 0:
        scale = _power(-exponent)
        k = np.rint(x * scale)
        return k, k / scale
    scale = _power(exponent)
    k = np.rint(x / scale)
    return k, k * scale


def _integers(x: FloatArray, precision: Precision) -> tuple[IntArray, list[tuple[int, int]]]:
    """The stored integers (c, n) of columns x (c, n) and each column's (mode, exponent): the
    coarsest grid every value sits on (to one ulp), else the floor grid, else RAW."""
    k = np.empty(x.shape, dtype=np.int64)
    kinds: list[tuple[int, int]] = [(RAW, 0)] * x.shape[0]
    todo = np.arange(x.shape[0])
    for exponent in (*precision.exact_exponents, precision.floor_exponent):
        with np.errstate(invalid="ignore", over="ignore"):  # nan and inf fail the tests below
            grid, decoded = _grid(x[todo], exponent)
            ok = (np.abs(grid) < _GRID_LIMIT).all(axis=1)
            if exponent != precision.floor_exponent:
                near = np.abs(decoded - x[todo]) <= np.spacing(np.abs(x[todo]))
                ok &= near.all(axis=1)
        k[todo[ok]] = grid[ok]
        for j in todo[ok].tolist():
            kinds[j] = (DECIMAL, exponent)
        todo = todo[~ok]
        if todo.size == 0:
            return k, kinds
    k[todo] = x[todo].view(np.int64)
    return k, kinds


def _residuals(k: IntArray, raw: NDArray[np.bool_]) -> tuple[IntArray, IntArray]:
    """Delta residuals (c, n) with their first `order` steps zero, and each column's order."""
    n_cols, n = k.shape
    orders = np.zeros((3, n_cols, n), dtype=np.int64)
    orders[0] = k
    np.subtract(k[:, 1:], k[:, :-1], out=orders[1, :, 1:])
    np.subtract(orders[1, :, 2:], orders[1, :, 1:-1], out=orders[2, :, 2:])
    if n <= 2:
        order = np.full(n_cols, n - 1)
    else:  # a float accumulator: integer sums of |residual| could overflow
        order = np.abs(orders).sum(axis=2, dtype=np.float64).argmin(axis=0)
    order[raw] = 0  # bit patterns are not numbers to difference
    return orders[order, np.arange(n_cols)], order


def encode_plain(values: FloatArray) -> bytes:
    """The PLAIN blob of values (n, c): every float64 as it is."""
    x = np.asarray(values, dtype="<f8").reshape(len(values), -1)
    return _HEAD.pack(PLAIN, x.shape[1], x.shape[0], 8) + x.tobytes()


def _columns(values: FloatArray) -> FloatArray:
    """Values (n, c) as contiguous columns (c, n) of float64."""
    return np.ascontiguousarray(np.asarray(values, dtype=np.float64).reshape(len(values), -1).T)


def _clock_dt(x: FloatArray, start_step: int, precision: Precision) -> float | None:
    """dt when columns x (1, n) are the loop's clock and the signal keeps it as TIME_GRID."""
    return _time_grid_dt(x[0], start_step) if precision.time_grid and x.shape[0] == 1 else None


def as_sealed(
    values: FloatArray, start_step: int, precision: Precision
) -> tuple[FloatArray, tuple[IntArray, list[int | None]] | None]:
    """What a sealed block of `values` (n, c) keeps, without packing it: the (n, c) floats it
    decodes to, and its (k (n, c), exponent per column) as `decimal_parts` gives them (None for
    the loop's clock on its grid). A read of an open row passes its PLAIN values through this,
    so that it gives what the same read gives once the row is sealed: a column's value does not
    depend on the block around it (the decimal a value sits on, or its floor-grid rounding, is
    the same whichever grid the column takes), except in a column that a non-finite or huge
    value elsewhere in the block keeps RAW, where the sealed block keeps the floats as they came."""
    x = _columns(values)
    if x.shape[1] and _clock_dt(x, start_step, precision) is not None:
        return x.T, None
    k, kinds = _integers(x, precision)
    exponents = [e if mode == DECIMAL else None for mode, e in kinds]
    return _as_floats(k, kinds).T, (k.T, exponents)


def encode_signal(
    values: FloatArray, start_step: int, precision: Precision
) -> tuple[bytes, FloatArray]:
    """The PACKED blob of a block's signal `values` (n, c) for steps start_step .. start_step +
    n − 1, and the (n, c) values it decodes to (computed as the decoder will)."""
    x = _columns(values)
    n_cols, n = x.shape
    if n == 0:
        raise ValueError("encode_signal: a block needs at least one step")
    dt = _clock_dt(x, start_step, precision)
    if dt is not None:
        blob = _HEAD.pack(PACKED, n_cols, n, 0) + _COLUMN.pack(TIME_GRID, 0, 0, 0, 0, dt)
        return blob, x.T
    k, kinds = _integers(x, precision)
    raw = np.array([mode == RAW for mode, _ in kinds])
    residual, order = _residuals(k, raw)
    first = k[:, 0]
    second = k[:, 1] - first if n > 1 else np.zeros(n_cols, dtype=np.int64)
    table = b"".join(
        _COLUMN.pack(mode, e, int(o), int(a), int(b), 0.0)
        for (mode, e), o, a, b in zip(kinds, order, first, second, strict=True)
    )
    zigzag = ((residual << 1) ^ (residual >> 63)).view(np.uint64)
    top = int(zigzag.max())
    width = next(w for w in _WIDTHS if w == 8 or top < 1 << (8 * w))
    planes = zigzag.astype(f"<u{width}").view(np.uint8).reshape(n_cols * n, width).T
    payload = zlib.compress(planes.tobytes(), ZLIB_LEVEL)
    return _HEAD.pack(PACKED, n_cols, n, width) + table + payload, _as_floats(k, kinds).T


def _parse(blob: bytes) -> tuple[int, int, int, list[tuple[int, int, int, int, int, float]]]:
    """(steps, columns, width, column table) of a blob; BlobError if it cannot be read."""
    if len(blob) < _HEAD.size:
        raise BlobError(f"sample blob of {len(blob)} bytes is shorter than its header")
    fmt, n_cols, n, width = _HEAD.unpack_from(blob)
    if fmt != PACKED:
        raise BlobError(f"sample blob format {fmt}; this build reads {PACKED} and {PLAIN}")
    if len(blob) < _HEAD.size + n_cols * _COLUMN.size:
        raise BlobError("sample blob is truncated in its column table")
    table = [_COLUMN.unpack_from(blob, _HEAD.size + j * _COLUMN.size) for j in range(n_cols)]
    return n, n_cols, width, table


def _integrate(residual: IntArray, order: list[int], first: IntArray, second: IntArray) -> None:
    """Undo the delta coding in place, column by order group (the inverse of `_residuals`)."""
    for o in set(order):
        if o == 0:
            continue
        rows = [j for j, oj in enumerate(order) if oj == o]
        whole = len(rows) == len(order)
        r = residual if whole else residual[rows]
        c1 = np.cumsum(r, axis=1)
        if o == 1:
            k = c1 + first[rows, None]
        else:
            c1 += second[rows, None]
            c1[:, 0] = 0
            k = np.cumsum(c1, axis=1) + first[rows, None]
        if whole:
            residual[:] = k
        else:
            residual[rows] = k


def is_plain(blob: bytes) -> bool:
    """Whether a blob is PLAIN (an open row's values as they came) rather than PACKED."""
    return blob[:1] == bytes([PLAIN])


def decode_signal(blob: bytes, start_step: int) -> FloatArray:
    """The (n, c) float64 values of a PACKED blob written for start_step, or of a PLAIN one."""
    if is_plain(blob) and len(blob) >= _HEAD.size:
        _fmt, n_cols, n, _width = _HEAD.unpack_from(blob)
        if len(blob) != _HEAD.size + 8 * n * n_cols:
            raise BlobError(f"plain sample blob of {len(blob)} bytes for {n} x {n_cols} values")
        return np.frombuffer(blob, "<f8", n * n_cols, _HEAD.size).reshape(n, n_cols)
    n, n_cols, width, table = _parse(blob)
    if table and table[0][0] == TIME_GRID:
        steps = np.arange(start_step, start_step + n, dtype=np.float64)
        return (steps * table[0][5]).reshape(n, 1)
    k = _integers_of(blob, n, n_cols, width, table)
    return _as_floats(k, [(c[0], c[1]) for c in table]).T


def _integers_of(
    blob: bytes, n: int, n_cols: int, width: int, table: list[tuple[int, int, int, int, int, float]]
) -> IntArray:
    """The stored integers (c, n) of a PACKED blob (undoing zlib, planes, zig-zag, deltas)."""
    payload = zlib.decompress(blob[_HEAD.size + n_cols * _COLUMN.size :])
    if len(payload) != n * n_cols * width:
        raise BlobError(f"sample blob payload: {len(payload)} bytes for {n} x {n_cols} x {width}")
    planes = np.frombuffer(payload, np.uint8).reshape(width, n_cols * n)
    z = planes[0] if width == 1 else np.ascontiguousarray(planes.T).view(f"<u{width}")[:, 0]
    one = z.dtype.type(1)
    signed = ((z >> one) ^ (z.dtype.type(0) - (z & one))).view(f"<i{width}")
    k = signed.astype(np.int64).reshape(n_cols, n)
    first = np.array([c[3] for c in table], dtype=np.int64)
    second = np.array([c[4] for c in table], dtype=np.int64)
    _integrate(k, [c[2] for c in table], first, second)
    return k


def decimal_parts(blob: bytes) -> tuple[IntArray, list[int | None]] | None:
    """(k (n, c), exponent per column, None where RAW) of a PACKED DECIMAL blob: the value of
    column j is the decimal k · 10^e exactly; None for a PLAIN or TIME_GRID blob (exports
    print a PLAIN one's `as_sealed` parts, the loop's clock from its floats)."""
    if blob[:1] != bytes([PACKED]):
        return None
    n, n_cols, width, table = _parse(blob)
    if table and table[0][0] == TIME_GRID:
        return None
    k = _integers_of(blob, n, n_cols, width, table)
    return k.T, [e if mode == DECIMAL else None for mode, e, *_ in table]


def _as_floats(k: IntArray, kinds: list[tuple[int, int]]) -> FloatArray:
    """The values (c, n) of stored integers: the float64 nearest k · 10^e, or the float64 bits
    of a RAW column."""
    divide = np.array([_power(-e) if e < 0 else 1.0 for _, e in kinds])[:, None]
    multiply = np.array([_power(e) if e >= 0 else 1.0 for _, e in kinds])[:, None]
    out = k * multiply / divide
    for j, (mode, _) in enumerate(kinds):
        if mode == RAW:
            out[j] = k[j].view(np.float64)
    return out
