"""The row-per-sample layout of revision 0001 (`sample`: one row per bellow per step), kept for
the migration that converts it to blocks (and back) and for the storage benchmark that measures
it beside the block store. Nothing in the service reads or writes it.

The table is declared on its own MetaData, so the models (and `alembic check`) do not see it.
"""

from __future__ import annotations

from collections.abc import Iterator
from itertools import chain

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import (
    Column,
    Connection,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    Table,
    insert,
    select,
)

from backend.storage.layout import N_BELLOWS
from loop.closed_loop import SAMPLE_FIELDS

FloatArray = NDArray[np.float64]

metadata = MetaData()
SAMPLE = Table(
    "sample",
    metadata,
    Column("id", Integer, primary_key=True),
    Column("run_id", Integer, ForeignKey("run.id", ondelete="CASCADE"), nullable=False),
    Column("step", Integer, nullable=False),
    Column("bellow", Integer, nullable=False),
    Column("t_s", Float, nullable=False),
    *(Column(name, Float, nullable=False) for name in SAMPLE_FIELDS),
    Index("ix_sample_run_id_step", "run_id", "step"),
)
_ROW_KEYS = ("run_id", "step", "bellow", "t_s", *SAMPLE_FIELDS)


def insert_rows(conn: Connection, *, run_id: int, start_step: int, batch: FloatArray) -> int:
    """Insert a packed batch (k, 36) as 5 rows per step in one executemany (revision 0001's
    `crud.insert_samples`, rows as tuples to the driver); returns the rows inserted."""
    k = batch.shape[0]
    if k == 0:
        return 0
    n_fields = len(SAMPLE_FIELDS)
    table = np.empty((k * N_BELLOWS, 3 + n_fields))
    table[:, 0] = np.repeat(np.arange(start_step, start_step + k), N_BELLOWS)
    table[:, 1] = np.tile(np.arange(N_BELLOWS), k)
    table[:, 2] = np.repeat(batch[:, 0], N_BELLOWS)
    table[:, 3:] = (
        batch[:, 1:].reshape(k, n_fields, N_BELLOWS).transpose(0, 2, 1).reshape(-1, n_fields)
    )
    rows = [(run_id, int(r[0]), int(r[1]), *r[2:]) for r in table.tolist()]
    sql = str(insert(SAMPLE).compile(dialect=conn.dialect, column_keys=list(_ROW_KEYS)))
    conn.exec_driver_sql(sql, rows)
    return len(rows)


def iter_batches(
    conn: Connection, *, run_id: int, chunk_steps: int = 4096
) -> Iterator[tuple[NDArray[np.int64], FloatArray]]:
    """(steps (k,), packed batch (k, 36)) of a run's rows in step order, chunk_steps at a time.

    Raises ValueError for a step that does not have exactly one row per bellow."""
    fields = [SAMPLE.c[name] for name in SAMPLE_FIELDS]
    width = 3 + len(SAMPLE_FIELDS)
    start = -1
    while True:
        query = (
            select(SAMPLE.c.step, SAMPLE.c.bellow, SAMPLE.c.t_s, *fields)
            .where(SAMPLE.c.run_id == run_id, SAMPLE.c.step > start)
            .order_by(SAMPLE.c.step, SAMPLE.c.bellow)
            .limit(chunk_steps * N_BELLOWS)
        )
        rows = conn.execute(query).all()
        if not rows:
            return
        flat = np.fromiter(chain.from_iterable(rows), np.float64, count=len(rows) * width)
        table = flat.reshape(-1, width)
        last = table[-1, 0]
        if len(rows) == chunk_steps * N_BELLOWS:  # the last step may continue in the next chunk
            table = table[table[:, 0] < last] if (table[:, 0] < last).any() else table
        yield _packed(run_id, table)
        start = int(table[-1, 0])


def _packed(run_id: int, table: FloatArray) -> tuple[NDArray[np.int64], FloatArray]:
    """Rows (step, bellow, t_s, fields...) of whole steps -> (steps, packed batch)."""
    if (
        table.shape[0] % N_BELLOWS
        or not (table[:, 1].reshape(-1, N_BELLOWS) == np.arange(N_BELLOWS)).all()
    ):
        raise ValueError(f"run {run_id}: a step near {int(table[0, 0])} lacks a bellow's row")
    steps = table[::N_BELLOWS, 0].astype(np.int64)
    if not (table[:, 0].reshape(-1, N_BELLOWS) == steps[:, None]).all():
        raise ValueError(f"run {run_id}: a step near {int(steps[0])} lacks a bellow's row")
    k = steps.size
    values = table[:, 3:].reshape(k, N_BELLOWS, -1).transpose(0, 2, 1).reshape(k, -1)
    return steps, np.concatenate([table[::N_BELLOWS, 2:3], values], axis=1)
