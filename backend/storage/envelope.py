"""The multi-resolution min/max envelope of a run, kept up to date as its samples are written.

Level L has buckets of BUCKET_STEPS[L] = 64 · 4^L steps, aligned to absolute step numbers
(bucket b covers steps b·size .. (b + 1)·size − 1). For every bucket it keeps how many samples
it holds and the min and max of every packed-batch column (t_s, then each field of each
bellow), which are stored sample values, so the maximum drawn from buckets is the true maximum.
ENVELOPE_CHUNK consecutive buckets of one level share a row of `sample_envelope`: counts, mins
and maxes as little-endian arrays, zlib-packed (half the size; a row is rewritten only when a
block is sealed into it, so at most 16 times).

Sealing a block merges its stored values into the buckets they fall into (min of mins, max of
maxes, sum of counts; a block is sealed once, so nothing is counted twice). A read of a window at
a resolution of `size` steps touches at most about 2 × (window / size) buckets of the level it
uses (backend/storage/window.py). NaN is ignored by the min and max (fmin / fmax); a
bucket with no finite value keeps ±inf.
"""

from __future__ import annotations

import zlib
from typing import Final

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Connection, and_, bindparam, insert, literal_column, or_, select, update

from backend.db.models import SampleEnvelope
from backend.db.statements import Statement
from backend.storage.layout import BATCH_COLUMNS

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

BUCKET_STEPS: Final = tuple(64 * 4**level for level in range(6))
ENVELOPE_CHUNK: Final = 16  # buckets per row
_VERSION: Final = b"\x01"
_TABLE = SampleEnvelope.__table__  # type: ignore[attr-defined]
_SELECT = Statement(
    select(_TABLE.c.chunk, _TABLE.c.data).where(
        _TABLE.c.run_id == bindparam("run_id"),
        _TABLE.c.level == bindparam("level"),
        _TABLE.c.chunk >= bindparam("chunk_from"),
        _TABLE.c.chunk < bindparam("chunk_to"),
    )
)
_SELECT_SPAN = Statement(
    select(_TABLE.c.level, _TABLE.c.chunk, _TABLE.c.data).where(
        _TABLE.c.run_id == bindparam("run_id"),
        or_(
            *(
                and_(
                    _TABLE.c.level == literal_column(str(level)),
                    _TABLE.c.chunk >= bindparam(f"chunk_from_{level}"),
                    _TABLE.c.chunk <= bindparam(f"chunk_to_{level}"),
                )
                for level in range(len(BUCKET_STEPS))
            )
        ),
    )
)
_INSERT = Statement(insert(_TABLE))
_UPDATE = Statement(
    update(_TABLE)
    .where(
        _TABLE.c.run_id == bindparam("key_run_id"),
        _TABLE.c.level == bindparam("key_level"),
        _TABLE.c.chunk == bindparam("key_chunk"),
    )
    .values(data=bindparam("data"))
)


class Buckets:
    """count (n,), lo (n, BATCH_COLUMNS) and hi of n consecutive buckets of one level."""

    def __init__(self, n: int) -> None:
        self.count = np.zeros(n, dtype=np.int64)
        self.lo = np.full((n, BATCH_COLUMNS), np.inf)
        self.hi = np.full((n, BATCH_COLUMNS), -np.inf)

    def to_bytes(self) -> bytes:
        body = b"".join((self.count.astype("<i8").tobytes(), self.lo.tobytes(), self.hi.tobytes()))
        return _VERSION + zlib.compress(body, 1)

    @classmethod
    def from_bytes(cls, blob: bytes) -> Buckets:
        n = ENVELOPE_CHUNK
        body = zlib.decompress(blob[1:]) if blob[:1] == _VERSION else b""
        if len(body) != 8 * n * (1 + 2 * BATCH_COLUMNS):
            raise ValueError(f"envelope row of {len(blob)} bytes, version {blob[:1]!r}: unreadable")
        out = cls.__new__(cls)
        out.count = np.frombuffer(body, "<i8", n).copy()
        values = np.frombuffer(body, "<f8", 2 * n * BATCH_COLUMNS, 8 * n).reshape(2, n, -1)
        out.lo, out.hi = values[0].copy(), values[1].copy()
        return out


def reduce_steps(
    steps: IntArray, values: FloatArray, size: int
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """(bucket ids, counts, mins, maxes) of the samples at increasing steps (k,), values (k, c),
    in buckets of `size` steps (only the buckets that hold a sample)."""
    ids = steps // size
    starts = np.flatnonzero(np.concatenate([[True], ids[1:] != ids[:-1]]))
    counts = np.diff(np.append(starts, steps.size))
    lo = np.fmin.reduceat(values, starts, axis=0)
    hi = np.fmax.reduceat(values, starts, axis=0)
    return ids[starts], counts, lo, hi


Rows = list[dict[str, object]]


def merge_segment(conn: Connection, *, run_id: int, start_step: int, values: FloatArray) -> None:
    """Merge the contiguous steps start_step.. (values (k, BATCH_COLUMNS), as stored) into every
    level: one read of the rows they touch, one write of each level's changed rows."""
    write_merge(conn, plan_merge(conn, run_id=run_id, start_step=start_step, values=values))


def write_merge(conn: Connection, plan: tuple[Rows, Rows]) -> None:
    """Write the rows of a `plan_merge` (updates, inserts)."""
    _UPDATE.run_many(conn, plan[0])
    _INSERT.run_many(conn, plan[1])


def plan_merge(
    conn: Connection, *, run_id: int, start_step: int, values: FloatArray
) -> tuple[Rows, Rows]:
    """The envelope rows (updates, inserts) that merge the contiguous steps start_step..
    (values (k, BATCH_COLUMNS), as stored) into every level; reads only."""
    end = start_step + values.shape[0] - 1
    steps = np.arange(start_step, end + 1)
    span = {
        f"chunk_{side}_{level}": step // (size * ENVELOPE_CHUNK)
        for level, size in enumerate(BUCKET_STEPS)
        for side, step in (("from", start_step), ("to", end))
    }
    stored = {
        (int(level), int(chunk)): Buckets.from_bytes(data)
        for level, chunk, data in _SELECT_SPAN.run(conn, run_id=run_id, **span)
    }
    updates: Rows = []
    inserts: Rows = []
    for level, size in enumerate(BUCKET_STEPS):
        ids, counts, lo, hi = reduce_steps(steps, values, size)
        chunks = ids // ENVELOPE_CHUNK
        for chunk in range(int(chunks[0]), int(chunks[-1]) + 1):
            rows = chunks == chunk
            local = ids[rows] - chunk * ENVELOPE_CHUNK
            buckets = stored.get((level, chunk)) or Buckets(ENVELOPE_CHUNK)
            buckets.count[local] += counts[rows]
            buckets.lo[local] = np.fmin(buckets.lo[local], lo[rows])
            buckets.hi[local] = np.fmax(buckets.hi[local], hi[rows])
            key = {"run_id": run_id, "level": level, "chunk": chunk}
            if (level, chunk) in stored:
                updates.append(
                    {f"key_{k}": v for k, v in key.items()} | {"data": buckets.to_bytes()}
                )
            else:
                inserts.append(key | {"data": buckets.to_bytes()})
    return updates, inserts


def _read_rows(
    conn: Connection, run_id: int, level: int, chunk_from: int, chunk_to: int
) -> dict[int, Buckets]:
    rows = _SELECT.run(conn, run_id=run_id, level=level, chunk_from=chunk_from, chunk_to=chunk_to)
    return {int(chunk): Buckets.from_bytes(data) for chunk, data in rows}


def read_buckets(
    conn: Connection, *, run_id: int, level: int, bucket_from: int, bucket_to: int
) -> Buckets:
    """Buckets bucket_from .. bucket_to − 1 of a level (count 0 where nothing is stored)."""
    out = Buckets(max(0, bucket_to - bucket_from))
    if bucket_to <= bucket_from:
        return out
    chunk_from = bucket_from // ENVELOPE_CHUNK
    chunk_to = (bucket_to - 1) // ENVELOPE_CHUNK + 1
    for chunk, stored in _read_rows(conn, run_id, level, chunk_from, chunk_to).items():
        lo = max(bucket_from, chunk * ENVELOPE_CHUNK)
        hi = min(bucket_to, (chunk + 1) * ENVELOPE_CHUNK)
        src = slice(lo - chunk * ENVELOPE_CHUNK, hi - chunk * ENVELOPE_CHUNK)
        dst = slice(lo - bucket_from, hi - bucket_from)
        out.count[dst] = stored.count[src]
        out.lo[dst] = stored.lo[src]
        out.hi[dst] = stored.hi[src]
    return out
