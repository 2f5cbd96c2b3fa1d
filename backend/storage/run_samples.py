"""A run's samples as the rest of the service reads and writes them: count, insert a batch, seal
the open tail, read a time range. Blocks, summaries and envelope are backend/storage/blocks.py;
bounded reads are backend/storage/reads.py."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Connection

from backend.storage import blocks as sample_blocks
from backend.storage import reads as sample_reads
from backend.storage.layout import N_BELLOWS, SIGNALS
from loop.closed_loop import SAMPLE_FIELDS


def count_samples(conn: Connection, *, run_id: int) -> int:
    """Stored bellow-samples of a run (5 per control step)."""
    return sample_reads.count_steps(conn, run_id=run_id) * N_BELLOWS


def insert_samples(
    conn: Connection, *, run_id: int, start_step: int, batch: NDArray[np.float64]
) -> int:
    """Store a packed batch (k, BATCH_COLUMNS) of steps start_step.. (t_s, then each
    SAMPLE_FIELDS name for bellows 0..4, field-major); returns the bellow-samples added. The
    caller commits. Blocks, summaries and envelope: backend/storage/blocks.py."""
    return sample_blocks.insert_samples(conn, run_id=run_id, start_step=start_step, batch=batch)


def seal_samples(conn: Connection, *, run_id: int) -> int:
    """Pack the run's open tail into blocks (its samples are complete), in the caller's
    transaction (with the run's end, so a retried end seals again); returns the tails sealed.
    Reads are the same before and after: sealing makes them cheaper and the run smaller."""
    return sample_blocks.seal_open_blocks(conn, run_id=run_id)


def read_samples(
    conn: Connection, *, run_id: int, t0: float | None = None, t1: float | None = None
) -> tuple[NDArray[np.int64], NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """(steps (n,), t_s (n,), {field: (n, 5)}) of the run's samples with t0 <= t_s <= t1, in
    step order. Decodes the whole range: for bounded reads use backend/storage/reads.py."""
    step_from = 0
    step_to = None
    if t0 is not None:
        first = sample_reads.step_at_time(conn, run_id=run_id, t_s=t0, after=True)
        step_from = first if first is not None else np.iinfo(np.int64).max
    if t1 is not None:
        last = sample_reads.step_at_time(conn, run_id=run_id, t_s=t1, after=False)
        step_to = last + 1 if last is not None else -1
    steps, values = sample_reads.read_range(
        conn, run_id=run_id, signals=SIGNALS, step_from=step_from, step_to=step_to
    )
    return steps, values["t_s"][:, 0].copy(), {name: values[name] for name in SAMPLE_FIELDS}
