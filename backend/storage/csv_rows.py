"""CSV rows of stored columns: decimals from their integers, floats from pyarrow's text.

A row is its columns' fields joined by ',' and ended by '\\n'. A column is either

- `Decimals(k, exponent)`: field i is the decimal number k[i] · 10^exponent, written out in
  full: for exponent < 0 the digits of |k| with the point −exponent places from the right, '0'
  before the point when |k| < 10^−exponent, '-' before a negative k (k = −102, exponent = −6 is
  "-0.000102"; k = 0 is "0.000000"); for exponent >= 0 the digits of k, then exponent zeros
  unless k = 0. That is pyarrow's text for a decimal64(18, −exponent) and for the int64
  k · 10^exponent, except that pyarrow writes a decimal below 10^−6 in E-notation ("0E-9");
- a float64 array: field i is pyarrow's cast of the float to text (the shortest digits that
  parse back to it; "nan", "inf"), which is what its CSV writer prints for a float64 column.

Why a compiled loop (`csv_kernel`, numba): pyarrow's writer spends about 2.6 µs of CPU on a row
of 37 decimal columns, the loop about 0.5 µs, so an export is bound by decoding the blocks,
not by printing them, and with the GIL released two export threads run at once.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from numpy.typing import NDArray

from backend.heap import freeze_long_lived
from backend.storage.codec import INT64_DIGITS

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Decimals:
    """A column of the decimal numbers k · 10^exponent, k (n,) int64."""

    k: IntArray
    exponent: int


CsvColumn = Decimals | FloatArray


def float_text(values: FloatArray) -> tuple[NDArray[np.int32], NDArray[np.uint8]]:
    """(start (n + 1,), bytes) of the floats' text: row i is bytes[start[i]:start[i + 1]]."""
    text = pc.cast(pa.array(np.ascontiguousarray(values, dtype=np.float64)), pa.string())
    _validity, starts, data = text.buffers()
    start = np.frombuffer(starts, np.int32, len(values) + 1, 4 * text.offset)
    return start, np.frombuffer(data, np.uint8) if data is not None else np.zeros(0, np.uint8)


def csv_rows(columns: Sequence[CsvColumn]) -> bytes:
    """The CSV rows (no header) of equal-length columns."""
    n = len(columns[0].k) if isinstance(columns[0], Decimals) else len(columns[0])
    k = np.zeros((len(columns), n), dtype=np.int64)
    exponent = np.zeros(len(columns), dtype=np.int64)
    text_of = np.full(len(columns), -1, dtype=np.int64)
    starts: list[NDArray[np.int64]] = []
    texts: list[NDArray[np.uint8]] = []
    size = 0
    for j, column in enumerate(columns):
        if isinstance(column, Decimals):
            k[j] = column.k
            exponent[j] = column.exponent
            places = max(-column.exponent, 0)
            # sign, digits ('0' and zeros before them when fewer than places), point, zeros
            # for exponent > 0, separator: the most csv_kernel.write_rows writes of a field
            size += n * (3 + max(INT64_DIGITS, places + 1) + max(column.exponent, 0))
        else:
            start, data = float_text(column)
            text_of[j] = len(texts)
            starts.append(start.astype(np.int64) + sum(len(t) for t in texts))
            texts.append(data)
            size += len(data) + n
    text_start = np.vstack(starts) if starts else np.zeros((0, n + 1), dtype=np.int64)
    text_bytes = np.concatenate(texts) if texts else np.zeros(0, dtype=np.uint8)
    out = np.empty(size, dtype=np.uint8)
    used = _write_rows()(k, exponent, text_of, text_start, text_bytes, out)
    return out[:used].tobytes()


@functools.cache
def _write_rows() -> Callable[..., int]:
    """csv_kernel.write_rows, imported on the first export (numba: 109 MB, about a second);
    its objects are then kept out of the collector's full passes (backend.heap)."""
    from backend.storage.csv_kernel import write_rows

    freeze_long_lived(collect_first=False)
    return cast(Callable[..., int], write_rows)
