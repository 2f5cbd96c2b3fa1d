"""A window of a run's samples at a bounded size: raw samples, or min/max buckets.

`read_window` answers for the steps whose t_s lies in [t0, t1] with at most `points` entries: the
samples themselves when the window holds no more steps than that (or a page of them, with a
cursor, when asked for raw samples), else buckets of `bucket_steps` steps (a multiple of an
envelope level's, aligned to step numbers), each with its sample count and the min and max of
every requested field. A bucket's max is the max of the stored samples in it, so the largest
value drawn for any window is the window's true maximum: the interior comes from the coarsest
envelope level finer than the bucket, and what the level cannot answer exactly is read raw: the
partial level buckets at the window's two edges and any block not yet sealed (the envelope holds
sealed blocks only). What is read stays within a few times the response: at most 2 × points level
buckets and less than two level buckets' worth of raw steps at the edges.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Connection

from backend.storage import envelope
from backend.storage import reads as sample_reads
from backend.storage.layout import signal_columns

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

DEFAULT_POINTS = 2000
MAX_POINTS = 10_000


@dataclass
class Window:
    """kind "raw": step, t_s and values {field: (n, 5)}; kind "envelope": the first step of each
    bucket, the times of its first and last sample, its count, and lo / hi {field: (n, 5)}."""

    kind: str
    bucket_steps: int
    step: IntArray
    t_s: FloatArray
    values: dict[str, FloatArray] = field(default_factory=dict)
    t_end_s: FloatArray | None = None
    count: IntArray | None = None
    lo: dict[str, FloatArray] = field(default_factory=dict)
    hi: dict[str, FloatArray] = field(default_factory=dict)
    next_cursor: int | None = None


def _bounds(
    conn: Connection, run_id: int, t0: float | None, t1: float | None
) -> tuple[int, int] | None:
    """[first, end) steps of the stored samples with t0 <= t_s <= t1, or None if there are none."""
    extent = sample_reads.extent(conn, run_id=run_id)
    if extent is None:
        return None
    first, end = extent.first_step, extent.end_step
    if t0 is not None:
        step = sample_reads.step_at_time(conn, run_id=run_id, t_s=t0, after=True)
        first = end if step is None else step
    if t1 is not None:
        step = sample_reads.step_at_time(conn, run_id=run_id, t_s=t1, after=False)
        end = first if step is None else step + 1
    return (first, end) if end > first else None


def _raw(
    conn: Connection, run_id: int, first: int, end: int, points: int, fields: Sequence[str]
) -> Window:
    steps, values = sample_reads.read_range(
        conn,
        run_id=run_id,
        signals=("t_s", *fields),
        step_from=first,
        step_to=end,
        limit=points + 1,
    )
    more = steps.size > points
    return Window(
        kind="raw",
        bucket_steps=1,
        step=steps[:points],
        t_s=values["t_s"][:points, 0],
        values={name: values[name][:points] for name in fields},
        next_cursor=int(steps[points]) if more else None,
    )


def _columns(fields: Sequence[str]) -> list[int]:
    """Batch columns of t_s and the fields, in that order."""
    cols = [0]
    for name in fields:
        s = signal_columns(name)
        cols.extend(range(s.start, s.stop))
    return cols


def _raw_buckets(
    conn: Connection,
    run_id: int,
    first: int,
    end: int,
    size: int,
    fields: Sequence[str],
    open_only: bool = False,
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    steps, values = sample_reads.read_range(
        conn,
        run_id=run_id,
        signals=("t_s", *fields),
        step_from=first,
        step_to=end,
        open_only=open_only,
    )
    matrix = np.concatenate([values["t_s"], *(values[name] for name in fields)], axis=1)
    if steps.size == 0:
        empty = np.empty((0, matrix.shape[1]))
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), empty, empty
    return envelope.reduce_steps(steps, matrix, size)


def _reduce_runs(
    ids: IntArray, count: IntArray, lo: FloatArray, hi: FloatArray
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Consecutive rows of equal bucket id (ids sorted) as one bucket: counts summed, lo the
    minimum, hi the maximum (NaN-ignoring)."""
    if ids.size == 0:
        return ids, count, lo, hi
    starts = np.flatnonzero(np.concatenate([[True], ids[1:] != ids[:-1]]))
    return (
        ids[starts],
        np.add.reduceat(count, starts),
        np.fmin.reduceat(lo, starts, axis=0),
        np.fmax.reduceat(hi, starts, axis=0),
    )


def _level_buckets(
    conn: Connection, run_id: int, level: int, first: int, end: int, size: int, cols: list[int]
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """The level's buckets over [first, end) (both on its grid) merged into buckets of size."""
    step = envelope.BUCKET_STEPS[level]
    stored = envelope.read_buckets(
        conn, run_id=run_id, level=level, bucket_from=first // step, bucket_to=end // step
    )
    ids = (np.arange(first // step, end // step) * step) // size
    keep = stored.count > 0
    ids, count = ids[keep], stored.count[keep]
    lo, hi = stored.lo[keep][:, cols], stored.hi[keep][:, cols]
    return _reduce_runs(ids, count, lo, hi)


def _merge(
    parts: list[tuple[IntArray, IntArray, FloatArray, FloatArray]],
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Buckets of several sources with the same bucket size, merged by bucket id."""
    ids = np.concatenate([p[0] for p in parts])
    order = np.argsort(ids, kind="stable")
    ids = ids[order]
    count = np.concatenate([p[1] for p in parts])[order]
    lo = np.concatenate([p[2] for p in parts])[order]
    hi = np.concatenate([p[3] for p in parts])[order]
    return _reduce_runs(ids, count, lo, hi)


def _envelope(
    conn: Connection, run_id: int, first: int, end: int, points: int, fields: Sequence[str]
) -> Window:
    need = math.ceil((end - first) / points)
    # the coarsest level whose buckets fit twice into the bucket size asked for: at most
    # 2 × points of its buckets are read, and the answer keeps at least points / 2 buckets
    levels = [lv for lv, step in enumerate(envelope.BUCKET_STEPS) if step <= 2 * need]
    cols = _columns(fields)
    step = envelope.BUCKET_STEPS[levels[-1]] if levels else 1
    size = step * math.ceil(need / step)
    while (end - 1) // size - first // size + 1 > points:  # a window off the grid: one more
        size += step
    if not levels:  # finer than the finest level: from the samples (under 32 × points steps)
        parts = [_raw_buckets(conn, run_id, first, end, size, fields)]
    else:
        level = levels[-1]
        inner_from = min(end, -(-first // step) * step)
        inner_to = max(inner_from, (end // step) * step)
        for _attempt in range(3):
            # The writer may seal open rows between these reads (each read is its own snapshot):
            # if the open rows changed meanwhile, a block could be missed or counted twice, so
            # read again (sealing happens once per BLOCK_STEPS steps: one retry is plenty).
            before = sample_reads.open_starts(conn, run_id=run_id, step_from=inner_from)
            parts = [
                _raw_buckets(conn, run_id, first, inner_from, size, fields),
                _level_buckets(conn, run_id, level, inner_from, inner_to, size, cols),
                _raw_buckets(conn, run_id, inner_from, inner_to, size, fields, open_only=True),
                _raw_buckets(conn, run_id, inner_to, end, size, fields),
            ]
            if sample_reads.open_starts(conn, run_id=run_id, step_from=inner_from) == before:
                break
    ids, count, lo, hi = _merge(parts)
    out = Window(
        kind="envelope",
        bucket_steps=size,
        step=np.maximum(ids * size, first),
        t_s=lo[:, 0],
        t_end_s=hi[:, 0],
        count=count,
    )
    offset = 1
    for name in fields:
        out.lo[name], out.hi[name] = lo[:, offset : offset + 5], hi[:, offset : offset + 5]
        offset += 5
    return out


def read_window(
    conn: Connection,
    *,
    run_id: int,
    fields: Sequence[str],
    t0: float | None = None,
    t1: float | None = None,
    points: int = DEFAULT_POINTS,
    raw: bool = False,
    cursor: int | None = None,
) -> Window:
    """The run's samples with t0 <= t_s <= t1 (all when None) in at most `points` entries (see
    the module doc); raw: samples whatever the window's length, from step `cursor` on."""
    bounds = _bounds(conn, run_id, t0, t1)
    if bounds is not None and cursor is not None:
        bounds = (max(bounds[0], cursor), bounds[1]) if cursor < bounds[1] else None
    if bounds is None:
        empty = np.empty(0)
        values = {name: np.empty((0, 5)) for name in fields}
        return Window("raw", 1, np.empty(0, dtype=np.int64), empty, values)
    first, end = bounds
    if raw or end - first <= points:
        return _raw(conn, run_id, first, end, points, fields)
    return _envelope(conn, run_id, first, end, points, fields)
