"""Reading a run's blocks: decoded signals over a step range, and where a time falls.

Only the blocks that overlap the range are read, and of those only the requested signals'
blobs are decoded, so a read costs what it returns, not what the run holds.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Connection, func, select

from backend.db.models import SampleBlock
from backend.storage.block_summary import BlockSummary
from backend.storage.codec import as_sealed, decode_signal, is_plain
from backend.storage.layout import BLOCK_STEPS, PRECISION

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
TABLE = SampleBlock.__table__  # type: ignore[attr-defined]


@dataclass(frozen=True)
class Extent:
    """What a run holds: steps first_step .. end_step − 1 (n_steps of them when no gap),
    times t_first_s .. t_last_s."""

    n_steps: int
    first_step: int
    end_step: int
    t_first_s: float
    t_last_s: float


def extent(conn: Connection, *, run_id: int) -> Extent | None:
    """The run's stored extent, or None if it has no samples."""
    row = conn.execute(
        select(
            func.sum(TABLE.c.n_steps),
            func.min(TABLE.c.start_step),
            func.max(TABLE.c.start_step + TABLE.c.n_steps),
            func.min(TABLE.c.t_first_s),
            func.max(TABLE.c.t_last_s),
        ).where(TABLE.c.run_id == run_id)
    ).one()
    if row[0] is None:
        return None
    return Extent(int(row[0]), int(row[1]), int(row[2]), float(row[3]), float(row[4]))


def count_steps(conn: Connection, *, run_id: int) -> int:
    """Stored control steps of a run."""
    query = select(func.coalesce(func.sum(TABLE.c.n_steps), 0)).where(TABLE.c.run_id == run_id)
    return int(conn.execute(query).scalar_one())


def iter_blocks(
    conn: Connection,
    *,
    run_id: int,
    signals: Sequence[str],
    step_from: int = 0,
    step_to: int | None = None,
    open_only: bool = False,
) -> Iterator[tuple[int, dict[str, FloatArray]]]:
    """(start_step, {signal: (n, c) values}) of each block overlapping [step_from, step_to), in
    step order, whole (not clipped to the range); open_only: only the rows not yet sealed."""
    columns = (TABLE.c.start_step, TABLE.c.n_steps, *(TABLE.c[name] for name in signals))
    query = select(*columns).where(
        TABLE.c.run_id == run_id,
        TABLE.c.start_step > step_from - BLOCK_STEPS,
        TABLE.c.start_step + TABLE.c.n_steps > step_from,
    )
    if step_to is not None:
        query = query.where(TABLE.c.start_step < step_to)
    if open_only:
        query = query.where(func.length(TABLE.c.summary) == 0)
    tail: list[tuple[int, dict[str, bytes]]] = []  # contiguous open rows not yet yielded
    tail_end = 0
    for row in conn.execute(query.order_by(TABLE.c.start_step)):
        start, n = int(row[0]), int(row[1])
        blobs = dict(zip(signals, row[2:], strict=True))
        is_open = any(is_plain(blob) for blob in blobs.values())
        if tail and (not is_open or start != tail_end):
            yield from _as_sealed(tail)
            tail = []
        if is_open:
            tail.append((start, blobs))
            tail_end = start + n
        else:
            yield start, {name: decode_signal(blob, start) for name, blob in blobs.items()}
    yield from _as_sealed(tail)


def _as_sealed(
    rows: list[tuple[int, dict[str, bytes]]],
) -> Iterator[tuple[int, dict[str, FloatArray]]]:
    """Contiguous open rows, each signal's values as sealing them will keep them
    (codec.as_sealed, once over the rows together): a read during a run gives the
    values the same read gives after it, not the floats as they came."""
    if not rows:
        return
    start = rows[0][0]
    sealed: dict[str, FloatArray] = {}
    sizes: list[int] = []
    for name in rows[0][1]:
        plain = [decode_signal(blobs[name], row_start) for row_start, blobs in rows]
        sizes = [len(values) for values in plain]
        sealed[name] = as_sealed(np.concatenate(plain), start, PRECISION[name])[0]
    at = 0
    for (row_start, _blobs), size in zip(rows, sizes, strict=True):
        yield row_start, {name: values[at : at + size] for name, values in sealed.items()}
        at += size


def read_range(
    conn: Connection,
    *,
    run_id: int,
    signals: Sequence[str],
    step_from: int = 0,
    step_to: int | None = None,
    limit: int | None = None,
    open_only: bool = False,
) -> tuple[IntArray, dict[str, FloatArray]]:
    """(steps (n,), {signal: (n, c)}) of the stored steps in [step_from, step_to), in order: the
    first `limit` of them if given (only the blocks needed are read)."""
    steps: list[IntArray] = []
    parts: dict[str, list[FloatArray]] = {name: [] for name in signals}
    found = 0
    for start, values in iter_blocks(
        conn,
        run_id=run_id,
        signals=signals,
        step_from=step_from,
        step_to=step_to,
        open_only=open_only,
    ):
        n = next(iter(values.values())).shape[0] if values else 0
        block_steps = np.arange(start, start + n)
        keep = block_steps >= step_from
        if step_to is not None:
            keep &= block_steps < step_to
        steps.append(block_steps[keep])
        for name in signals:
            parts[name].append(values[name][keep])
        found += int(keep.sum())
        if limit is not None and found >= limit:
            break
    out = {
        name: np.concatenate(p)[:limit] if p else np.empty((0, 1 if name == "t_s" else 5))
        for name, p in parts.items()
    }
    all_steps = np.concatenate(steps)[:limit] if steps else np.empty(0, dtype=np.int64)
    return all_steps, out


def open_starts(conn: Connection, *, run_id: int, step_from: int = 0) -> list[int]:
    """First steps of the run's rows not yet sealed, from step_from on (the run's open tail)."""
    query = select(TABLE.c.start_step).where(
        TABLE.c.run_id == run_id,
        TABLE.c.start_step + TABLE.c.n_steps > step_from,
        func.length(TABLE.c.summary) == 0,
    )
    return [int(s) for s in conn.execute(query.order_by(TABLE.c.start_step)).scalars()]


def step_at_time(conn: Connection, *, run_id: int, t_s: float, after: bool) -> int | None:
    """The first stored step with t_s >= t (after=True) or the last with t_s <= t (after=False);
    None if there is none."""
    if after:
        query = select(TABLE.c.start_step, TABLE.c.t_s).where(
            TABLE.c.run_id == run_id, TABLE.c.t_last_s >= t_s
        )
        query = query.order_by(TABLE.c.start_step).limit(1)
    else:
        query = select(TABLE.c.start_step, TABLE.c.t_s).where(
            TABLE.c.run_id == run_id, TABLE.c.t_first_s <= t_s
        )
        query = query.order_by(TABLE.c.start_step.desc()).limit(1)
    row = conn.execute(query).first()
    if row is None:
        return None
    t = decode_signal(row[1], int(row[0]))[:, 0]
    index = np.flatnonzero(t >= t_s)[0] if after else np.flatnonzero(t <= t_s)[-1]
    return int(row[0]) + int(index)


def summaries(
    conn: Connection, *, run_id: int
) -> tuple[IntArray, IntArray, list[BlockSummary | None]]:
    """(start steps, step counts, summaries) of every block of a run, in step order; a block not
    yet full has no stored summary (None)."""
    query = (
        select(TABLE.c.start_step, TABLE.c.n_steps, TABLE.c.summary)
        .where(TABLE.c.run_id == run_id)
        .order_by(TABLE.c.start_step)
    )
    rows = conn.execute(query).all()
    starts = np.array([r[0] for r in rows], dtype=np.int64)
    counts = np.array([r[1] for r in rows], dtype=np.int64)
    return starts, counts, [BlockSummary.from_bytes(r[2]) if r[2] else None for r in rows]
