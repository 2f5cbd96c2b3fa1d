"""The export's CSV rows against independent references: Python's decimal module for the text of
a decimal column, pyarrow's CSV writer for a float and an integer column, float() for both."""

from __future__ import annotations

import io
import math
from decimal import Decimal

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.storage.csv_rows import CsvColumn, Decimals, csv_rows

INT64 = st.integers(-(2**63), 2**63 - 1)
ROWS = st.integers(1, 40)


def decimal_text(k: int, exponent: int) -> str:
    """k · 10^exponent written out in full by Python's decimal module."""
    return format(Decimal(k).scaleb(exponent), "f")


def pyarrow_rows(columns: list[np.ndarray]) -> list[list[str]]:
    table = pa.Table.from_arrays(
        [pa.array(c) for c in columns], names=[str(i) for i in range(len(columns))]
    )
    sink = io.BytesIO()
    pa_csv.write_csv(table, sink, pa_csv.WriteOptions(include_header=False))
    return [line.split(",") for line in sink.getvalue().decode().splitlines()]


def fields(text: bytes) -> list[list[str]]:
    assert text.endswith(b"\n")
    return [line.split(",") for line in text.decode().split("\n")[:-1]]


@st.composite
def decimal_columns(draw: st.DrawFn) -> list[Decimals]:
    n = draw(ROWS)
    out = []
    for _ in range(draw(st.integers(1, 6))):
        exponent = draw(st.integers(-18, 4))
        bound = 2**63 - 1 if exponent <= 0 else (2**63 - 1) // 10**exponent
        ks = draw(
            st.lists(st.integers(-bound, bound) | st.integers(-1000, 1000), min_size=n, max_size=n)
        )
        out.append(Decimals(np.array(ks, dtype=np.int64), exponent))
    return out


@settings(max_examples=300, deadline=None)
@given(decimal_columns())
def test_decimals_are_written_out_in_full(columns: list[Decimals]) -> None:
    rows = fields(csv_rows(columns))
    assert len(rows) == len(columns[0].k)
    for i, row in enumerate(rows):
        expected = [decimal_text(int(c.k[i]), c.exponent) for c in columns]
        assert row == expected


@settings(max_examples=100, deadline=None)
@given(st.lists(INT64, min_size=1, max_size=40))
def test_extreme_integers(ks: list[int]) -> None:
    k = np.array(ks, dtype=np.int64)
    for exponent in (0, -1, -9, -19):
        rows = fields(csv_rows([Decimals(k, exponent)]))
        assert [r[0] for r in rows] == [decimal_text(v, exponent) for v in ks]


@settings(max_examples=100, deadline=None)
@given(st.integers(-6, 3), st.lists(st.integers(-(10**14), 10**14), min_size=1, max_size=40))
def test_decimals_as_pyarrow_wrote_them_before(exponent: int, ks: list[int]) -> None:
    """The export's text before this loop (pyarrow's writer of a decimal64, or of the int64
    k · 10^exponent) is kept byte for byte wherever pyarrow wrote no E-notation: exponents -6
    and up (it writes one below 10^-6 as "1E-7")."""
    k = np.array(ks, dtype=np.int64)
    if exponent < 0:
        kind = pa.decimal64(18, -exponent)
        column = pa.Array.from_buffers(kind, len(k), [None, pa.py_buffer(k.astype("<i8"))])
    else:
        column = pa.array(k * 10**exponent)
    sink = io.BytesIO()
    pa_csv.write_csv(pa.table({"x": column}), sink, pa_csv.WriteOptions(include_header=False))
    assert csv_rows([Decimals(k, exponent)]) == sink.getvalue()


FLOATS = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True, width=64)


@settings(max_examples=200, deadline=None)
@given(st.data())
def test_floats_and_integers_as_pyarrow_writes_them(data: st.DataObject) -> None:
    n = data.draw(ROWS)
    floats = np.array(data.draw(st.lists(FLOATS, min_size=n, max_size=n)), dtype=np.float64)
    ints = np.array(data.draw(st.lists(INT64, min_size=n, max_size=n)), dtype=np.int64)
    columns: list[CsvColumn] = [floats, Decimals(ints, 0), floats[::-1].copy()]
    rows = fields(csv_rows(columns))
    assert rows == pyarrow_rows([floats, ints, floats[::-1]])
    for row, value in zip(rows, floats, strict=True):
        parsed = float(row[0])
        assert parsed == value or (math.isnan(parsed) and math.isnan(value))


def test_mixed_row_reads_back() -> None:
    """A row like an export's: a step, the loop's clock as floats, decimals at several places."""
    steps = np.arange(1000, 1004, dtype=np.int64)
    clock = np.asarray(steps * 0.01, dtype=np.float64)
    text = csv_rows(
        [
            Decimals(steps, 0),
            clock,
            Decimals(np.array([0, -102, 1600, 5]), -6),
            Decimals(np.array([3, 0, -12, 7]), 2),
        ]
    ).decode()
    rows = [line.split(",") for line in text.splitlines()]
    assert [[r[0], r[2], r[3]] for r in rows] == [
        ["1000", "0.000000", "300"],
        ["1001", "-0.000102", "0"],
        ["1002", "0.001600", "-1200"],
        ["1003", "0.000005", "700"],
    ]
    assert rows[0][1] == "10"  # pyarrow's shortest text of 10.0
    assert [float(r[1]) for r in rows] == clock.tolist()
    assert "E" not in text
