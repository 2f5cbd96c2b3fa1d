"""Writing a run's samples as blocks: `insert_samples` is what the sample writer calls per batch.

A sealed block row holds BLOCK_STEPS contiguous steps (fewer at the end of a run or before a
gap), each signal PACKED (`codec`: exact on the sensors' grids, within
`layout.PRECISION` elsewhere), with its summary (`block_summary`) and with its stored
values merged into the envelope (`envelope`). Batches arrive in step order but not aligned to
blocks, so what follows the last sealed block is the run's open tail: each batch is inserted as
a row of its own, PLAIN (every float64 as it came, no summary), in the batch's own transaction.
The batch that completes BLOCK_STEPS steps of tail seals them: its transaction replaces the tail
rows by one packed block. A crash therefore loses nothing that was committed (the tail is rows
like any other, never only in memory), a rolled-back batch leaves the rows as they were, and no
batch rewrites what an earlier one wrote: a batch costs an insert of its own rows, and every
BLOCK_STEPS steps one packing. 1024 steps (10 s at 100 Hz) pack to within 2 % of 4096-step
blocks (bench/bench_storage.py). The tail that remains when a run ends is sealed then
(`seal_open_blocks`, called with the run's final metrics and by the start-up that marks a
killed run interrupted). Readers take open rows from their plain values, passed through what
sealing will keep (`codec.as_sealed`), so a read during a run gives the values the same
read gives after it; the envelope and the summaries only ever cover sealed blocks, and a sealed
block never changes.

Steps already stored are skipped (a batch replayed after a failed commit is idempotent); a
batch that starts after a gap starts a new tail, so a block never spans a hole.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Connection, bindparam, delete, func, insert, select

from backend.db.statements import Statement
from backend.storage import envelope
from backend.storage.block_summary import SUMMARY_SIGNALS, summarise
from backend.storage.codec import decode_signal, encode_plain, encode_signal
from backend.storage.layout import (
    BATCH_COLUMNS,
    BLOCK_STEPS,
    N_BELLOWS,
    PRECISION,
    SIGNALS,
    signal_columns,
)
from backend.storage.reads import TABLE

FloatArray = NDArray[np.float64]

_NEAR = Statement(
    select(TABLE.c.start_step, TABLE.c.n_steps, func.length(TABLE.c.summary) == 0).where(
        TABLE.c.run_id == bindparam("run_id"),
        TABLE.c.start_step >= bindparam("step_from"),
        TABLE.c.start_step < bindparam("step_to"),
    )
)
_OPEN = Statement(
    select(TABLE.c.start_step, TABLE.c.n_steps)
    .where(TABLE.c.run_id == bindparam("run_id"), func.length(TABLE.c.summary) == 0)
    .order_by(TABLE.c.start_step)
)
_OPEN_IN_RANGE = (
    TABLE.c.run_id == bindparam("run_id"),
    TABLE.c.start_step >= bindparam("step_from"),
    TABLE.c.start_step < bindparam("step_to"),
    func.length(TABLE.c.summary) == 0,
)
_OPEN_ROWS = Statement(
    select(TABLE.c.start_step, *(TABLE.c[name] for name in SIGNALS))
    .where(*_OPEN_IN_RANGE)
    .order_by(TABLE.c.start_step)
)
_DELETE_OPEN = Statement(delete(TABLE).where(*_OPEN_IN_RANGE))
_INSERT = Statement(insert(TABLE))


def packed_row(start_step: int, values: FloatArray) -> tuple[dict[str, Any], FloatArray]:
    """The sealed row of a block of steps start_step.. (values (n, BATCH_COLUMNS)) and its
    values as stored (what a read decodes)."""
    row: dict[str, Any] = {"start_step": start_step, "n_steps": values.shape[0]}
    stored = np.empty_like(values)
    for name in SIGNALS:
        cols = signal_columns(name)
        row[name], stored[:, cols] = encode_signal(values[:, cols], start_step, PRECISION[name])
    parts = (stored[:, 0], *(stored[:, signal_columns(name)] for name in SUMMARY_SIGNALS[1:]))
    row["summary"] = summarise(*parts).to_bytes()
    row["t_first_s"], row["t_last_s"] = float(stored[0, 0]), float(stored[-1, 0])
    return row, stored


def _plain_row(start_step: int, values: FloatArray) -> dict[str, Any]:
    row: dict[str, Any] = {name: encode_plain(values[:, signal_columns(name)]) for name in SIGNALS}
    row.update(start_step=start_step, n_steps=values.shape[0], summary=b"")
    row["t_first_s"], row["t_last_s"] = float(values[0, 0]), float(values[-1, 0])
    return row


def decode_block(start_step: int, blobs: dict[str, bytes]) -> FloatArray:
    """The (n, BATCH_COLUMNS) values of a block from its signal blobs."""
    return np.concatenate([decode_signal(blobs[name], start_step) for name in SIGNALS], axis=1)


def _open_values(conn: Connection, run_id: int, step_from: int, step_to: int) -> FloatArray:
    """The values of the run's open rows from step_from up to step_to (contiguous: a tail)."""
    rows = _OPEN_ROWS.run(conn, run_id=run_id, step_from=step_from, step_to=step_to).all()
    parts = [decode_block(int(r[0]), dict(zip(SIGNALS, r[1:], strict=True))) for r in rows]
    return np.concatenate(parts) if parts else np.empty((0, BATCH_COLUMNS))


def _seal(conn: Connection, run_id: int, start_step: int, values: FloatArray, open_to: int) -> None:
    """Insert values from start_step as packed blocks of at most BLOCK_STEPS steps, replacing
    the open rows in [start_step, open_to), and add them to the envelope. Everything is
    computed before the first write, so a failure while packing leaves the transaction as it
    was."""
    rows, stored = [], []
    for offset in range(0, values.shape[0], BLOCK_STEPS):
        row, kept = packed_row(start_step + offset, values[offset : offset + BLOCK_STEPS])
        rows.append(row)
        stored.append(kept)
    plan = envelope.plan_merge(
        conn, run_id=run_id, start_step=start_step, values=np.concatenate(stored)
    )
    _DELETE_OPEN.run(conn, run_id=run_id, step_from=start_step, step_to=open_to)
    for row in rows:
        _INSERT.run(conn, run_id=run_id, **row)
    envelope.write_merge(conn, plan)


def _tail_start(open_ends: dict[int, tuple[int, int]], step: int) -> int:
    """The first step of the run of contiguous open rows that ends at `step` (step if none)."""
    while step in open_ends:
        step = open_ends[step][0]
    return step


def _store_segment(
    conn: Connection, run_id: int, step: int, values: FloatArray, tail_from: int
) -> None:
    """Store new contiguous steps step.. after the open tail tail_from..step − 1: seal each
    BLOCK_STEPS the tail completes, insert the rest as one open row."""
    while values.shape[0]:
        if step - tail_from >= BLOCK_STEPS:
            # A filled hole joined two tails into one longer than a block: seal it whole (its
            # rows end at `step`, so no row is cut) and start a new tail here.
            _seal(conn, run_id, tail_from, _open_values(conn, run_id, tail_from, step), step)
            tail_from = step
            continue
        room = BLOCK_STEPS - (step - tail_from)
        if values.shape[0] < room:
            _INSERT.run(conn, run_id=run_id, **_plain_row(step, values))
            return
        head = _open_values(conn, run_id, tail_from, step) if step > tail_from else values[:0]
        _seal(conn, run_id, tail_from, np.concatenate([head, values[:room]]), step)
        step, values, tail_from = step + room, values[room:], step + room


def seal_open_blocks(conn: Connection, *, run_id: int) -> int:
    """Seal the run's open tail(s) (its samples are complete): each contiguous run of open rows
    becomes packed blocks (never longer than BLOCK_STEPS). Returns the tails sealed."""
    rows = _OPEN.run(conn, run_id=run_id).all()
    groups: list[tuple[int, int]] = []  # [first step, end step) of contiguous open rows
    for start, n in rows:
        if groups and groups[-1][1] == start:
            groups[-1] = (groups[-1][0], start + n)
        else:
            groups.append((int(start), int(start + n)))
    for first, end in groups:
        _seal(conn, run_id, first, _open_values(conn, run_id, first, end), end)
    return len(groups)


def _segments(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """[start, end) index ranges of the runs of True in mask."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def insert_samples(
    conn: Connection, *, run_id: int, start_step: int, batch: NDArray[np.float64]
) -> int:
    """Store a packed batch (k, BATCH_COLUMNS) of steps start_step.. into the run's blocks;
    returns the bellow-samples added (5 per step not already stored). The caller commits (one
    transaction per batch)."""
    batch = np.asarray(batch, dtype=np.float64)
    if batch.ndim != 2 or batch.shape[1] != BATCH_COLUMNS:
        raise ValueError(f"batch: expected shape (k, {BATCH_COLUMNS}), found {batch.shape}")
    if start_step < 0:
        raise ValueError(f"start_step must be >= 0, got {start_step}")
    k = batch.shape[0]
    if k == 0:
        return 0
    near = _NEAR.run(
        conn, run_id=run_id, step_from=start_step - BLOCK_STEPS, step_to=start_step + k
    )
    new = np.ones(k, dtype=bool)
    open_ends: dict[int, tuple[int, int]] = {}  # end step -> (start step, steps) of open blocks
    for first, n, is_open in near.all():
        new[max(first - start_step, 0) : max(first + n - start_step, 0)] = False
        if is_open:
            open_ends[first + n] = (first, n)
    for lo, hi in _segments(new):
        step = start_step + lo
        _store_segment(conn, run_id, step, batch[lo:hi], _tail_start(open_ends, step))
    return int(new.sum()) * N_BELLOWS
