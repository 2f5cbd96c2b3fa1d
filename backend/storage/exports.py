"""Whole-run exports that stream block by block: CSV text and a Parquet file.

Both have the columns of `antrum simulate --csv` (written here too, `write_recordings_csv`)
without its `run` column: `step`, `t_s`, then
`<field>_<bellow>` for every SAMPLE_FIELDS name and bellow 0..4, in SI units, and the same
values: the CSV prints each stored float so that parsing it gives that float back (a value on a
decimal grid as that decimal, straight from its stored integer; any other with the shortest
digits that round-trip), and the Parquet columns hold the floats themselves (step int64, the
rest float64, zstd-compressed, one row group per few blocks; each field's unit in its metadata).

The text is written by `csv_rows` (a compiled loop), a few blocks per task, in two threads
ahead of the response (it releases the GIL, as do zlib and pyarrow), so a run streams at
hundreds of thousands of rows a second (bench/bench_storage.py) with at most a few blocks in
memory. Each group of blocks is read in a short transaction of its own, so an export held open
by a slow client never pins the database.
"""

from __future__ import annotations

import io
from collections import deque
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
from numpy.typing import NDArray
from sqlalchemy import Engine, select

from backend.storage.codec import as_sealed, decimal_parts, decode_signal, is_plain
from backend.storage.csv_rows import CsvColumn, Decimals, csv_rows
from backend.storage.layout import N_BELLOWS, PRECISION, SIGNALS
from backend.storage.reads import TABLE
from loop.closed_loop import SAMPLE_FIELDS

FloatArray = NDArray[np.float64]

COLUMNS = ["step", "t_s"] + [f"{f}_{i}" for f in SAMPLE_FIELDS for i in range(N_BELLOWS)]
CSV_HEADER = ",".join(COLUMNS) + "\n"
_BLOCKS_PER_READ = 16
_BLOCKS_PER_TASK = 4
_AHEAD = 3  # tasks in flight: two formatting, one waiting (bounds what an export holds)
_WRITE = pa_csv.WriteOptions(include_header=False, batch_size=1 << 16)


Block = tuple[int, int, dict[str, bytes]]  # start step, steps, {signal: blob}


def _blocks(
    engine: Engine, run_id: int, t0_s: float | None = None, t1_s: float | None = None
) -> Iterator[Block]:
    """Every block of the run in step order (only those with a sample in [t0_s, t1_s] when
    given), read a few blocks per transaction."""
    after = -1
    while True:
        query = (
            select(TABLE.c.start_step, TABLE.c.n_steps, *(TABLE.c[name] for name in SIGNALS))
            .where(TABLE.c.run_id == run_id, TABLE.c.start_step > after)
            .order_by(TABLE.c.start_step)
            .limit(_BLOCKS_PER_READ)
        )
        if t0_s is not None:
            query = query.where(TABLE.c.t_last_s >= t0_s)
        if t1_s is not None:
            query = query.where(TABLE.c.t_first_s <= t1_s)
        with engine.connect() as conn:
            rows = conn.execute(query).all()
        for row in rows:
            yield int(row[0]), int(row[1]), dict(zip(SIGNALS, row[2:], strict=True))
        if len(rows) < _BLOCKS_PER_READ:
            return
        after = int(rows[-1][0])


def _signal_columns(name: str, blob: bytes, start_step: int) -> list[CsvColumn]:
    """A signal's columns of one block as they print: the stored decimals of a DECIMAL column
    (exactly the decimal the value is), else the floats (a RAW column, the loop's clock)."""
    values: FloatArray | None = None
    if is_plain(blob):  # an open row of a live run: what its sealed block will print
        values, parts = as_sealed(decode_signal(blob, start_step), start_step, PRECISION[name])
    else:
        parts = decimal_parts(blob)
    out: list[CsvColumn] = []
    for j in range(1 if name == "t_s" else N_BELLOWS):
        exponent = None if parts is None else parts[1][j]
        if parts is not None and exponent is not None:
            out.append(Decimals(parts[0][:, j], exponent))
        else:
            values = decode_signal(blob, start_step) if values is None else values
            out.append(values[:, j])
    return out


def _format(blocks: list[Block]) -> bytes:
    """The CSV rows of some blocks, block by block."""
    text = []
    for start, n, blobs in blocks:
        columns: list[CsvColumn] = [Decimals(np.arange(start, start + n, dtype=np.int64), 0)]
        for name in SIGNALS:
            columns.extend(_signal_columns(name, blobs[name], start))
        text.append(csv_rows(columns))
    return b"".join(text)


def _groups(
    engine: Engine,
    run_id: int,
    size: int,
    t0_s: float | None = None,
    t1_s: float | None = None,
) -> Iterator[list[Block]]:
    group: list[Block] = []
    for block in _blocks(engine, run_id, t0_s, t1_s):
        group.append(block)
        if len(group) == size:
            yield group
            group = []
    if group:
        yield group


def csv_chunks(engine: Engine, run_id: int) -> Iterator[bytes]:
    """The CSV of a run: the header, then the text of a few blocks at a time, in order."""
    yield CSV_HEADER.encode()
    with ThreadPoolExecutor(max_workers=2, thread_name_prefix="csv-export") as pool:
        pending: deque[Future[bytes]] = deque()
        for group in _groups(engine, run_id, _BLOCKS_PER_TASK):
            pending.append(pool.submit(_format, group))
            if len(pending) >= _AHEAD:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


def parquet_schema() -> pa.Schema:
    """step int64, t_s and every `<field>_<bellow>` float64, each with its unit."""
    fields = [pa.field("step", pa.int64(), nullable=False)]
    for column in COLUMNS[1:]:
        signal = column if column == "t_s" else column.rsplit("_", 1)[0]
        unit = {"unit": PRECISION[signal].unit}
        fields.append(pa.field(column, pa.float64(), nullable=False, metadata=unit))
    return pa.schema(fields, metadata={"source": "antrum", "units": "SI"})


class _Spool(io.RawIOBase):
    """A write-only file whose bytes are taken out as they come (a streamed response)."""

    def __init__(self) -> None:
        self._parts: list[bytes] = []
        self._written = 0

    def writable(self) -> bool:
        return True

    def write(self, data: Any) -> int:
        chunk = bytes(data)
        self._parts.append(chunk)
        self._written += len(chunk)
        return len(chunk)

    def tell(self) -> int:
        return self._written

    def take(self) -> bytes:
        out, self._parts = b"".join(self._parts), []
        return out


def _float_table(blocks: list[Block], schema: pa.Schema) -> pa.Table:
    steps: list[NDArray[np.int64]] = []
    columns: list[list[FloatArray]] = [[] for _ in COLUMNS[1:]]
    for start, n, blobs in blocks:
        j = 0
        for name in SIGNALS:
            values = decode_signal(blobs[name], start)
            if is_plain(blobs[name]):  # an open row of a live run, as its sealed block will be
                values = as_sealed(values, start, PRECISION[name])[0]
            for c in range(values.shape[1]):
                columns[j].append(np.ascontiguousarray(values[:, c]))
                j += 1
        steps.append(np.arange(start, start + n, dtype=np.int64))
    arrays = [pa.array(np.concatenate(steps))] + [pa.array(np.concatenate(c)) for c in columns]
    return pa.Table.from_arrays(arrays, schema=schema)


def parquet_chunks(
    engine: Engine,
    run_id: int,
    blocks_per_group: int = 64,
    t0_s: float | None = None,
    t1_s: float | None = None,
) -> Iterator[bytes]:
    """The Parquet file of a run, a row group (blocks_per_group blocks) at a time; with t0_s
    or t1_s only the steps with t0_s <= t_s <= t1_s (the same rule as a window's)."""
    schema = parquet_schema()
    spool = _Spool()
    with pq.ParquetWriter(spool, schema, compression="zstd") as writer:
        for group in _groups(engine, run_id, blocks_per_group, t0_s, t1_s):
            table = _float_table(group, schema)
            if t0_s is not None or t1_s is not None:
                table = _within(table, t0_s, t1_s)
            writer.write_table(table)
            yield spool.take()
    yield spool.take()


def _within(table: pa.Table, t0_s: float | None, t1_s: float | None) -> pa.Table:
    """The rows of `table` with t0_s <= t_s <= t1_s (a bound None: open)."""
    t_s = table.column("t_s").to_numpy()
    keep = np.ones(t_s.shape, dtype=bool)
    if t0_s is not None:
        keep &= t_s >= t0_s
    if t1_s is not None:
        keep &= t_s <= t1_s
    return table if bool(keep.all()) else table.filter(pa.array(keep))


def recording_table(label: str, t_s: FloatArray, fields: dict[str, FloatArray]) -> pa.Table:
    """An in-memory run (a Recording's t_s (n,) and fields (n, 5)) in the export's columns,
    after a `run` column holding its label."""
    n = t_s.shape[0]
    arrays: list[pa.Array] = [
        pa.array([label] * n, type=pa.string()),
        pa.array(np.arange(n, dtype=np.int64)),
        pa.array(np.ascontiguousarray(t_s, dtype=np.float64)),
    ]
    for name in SAMPLE_FIELDS:
        values = fields[name]
        arrays.extend(pa.array(np.ascontiguousarray(values[:, i])) for i in range(N_BELLOWS))
    return pa.Table.from_arrays(arrays, names=["run", *COLUMNS])


def write_recordings_csv(
    path: Path, runs: dict[str, tuple[FloatArray, dict[str, FloatArray]]]
) -> None:
    """The CSV of `antrum simulate --csv`: the export's columns after `run`, every float with
    the shortest digits that give it back (pyarrow's writer, whose float text the export's
    float columns share)."""
    with path.open("wb") as sink:
        sink.write(("run," + CSV_HEADER).encode())
        for label, (t_s, fields) in runs.items():
            pa_csv.write_csv(recording_table(label, t_s, fields), sink, _WRITE)
