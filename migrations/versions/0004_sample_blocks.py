"""Samples in blocks: sample_block (one row per run per block of steps, a packed blob per signal)
and sample_envelope (multi-resolution min/max); every run's `sample` rows are converted, then
the row-per-sample table is dropped. The downgrade converts the blocks back into rows.

The conversion writes through the service's own store (`backend.storage.blocks`), so a
converted run is exactly what the writer would have stored for the same batches; values are kept
to the precision of `backend.storage.layout` (exact on the sensors' grids).

Revision ID: 0004_sample_blocks
Revises: 0003_run_config
Create Date: 2026-12-16 02:30:32.418206
"""

from collections.abc import Sequence

import numpy as np
import sqlalchemy as sa
from alembic import op

from backend.storage import blocks as sample_blocks
from backend.storage import legacy_rows
from backend.storage import reads as sample_reads
from backend.storage.layout import SIGNALS

revision: str = "0004_sample_blocks"
down_revision: str | None = "0003_run_config"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def _blob(name: str) -> sa.Column:
    return sa.Column(name, sa.LargeBinary(), nullable=False)


def upgrade() -> None:
    op.create_table(
        "sample_block",
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("start_step", sa.Integer(), nullable=False),
        sa.Column("n_steps", sa.Integer(), nullable=False),
        sa.Column("t_first_s", sa.Float(), nullable=False),
        sa.Column("t_last_s", sa.Float(), nullable=False),
        *(_blob(name) for name in SIGNALS),
        _blob("summary"),
        sa.ForeignKeyConstraint(["run_id"], ["run.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("run_id", "start_step"),
    )
    op.create_table(
        "sample_envelope",
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("level", sa.Integer(), nullable=False),
        sa.Column("chunk", sa.Integer(), nullable=False),
        _blob("data"),
        sa.ForeignKeyConstraint(["run_id"], ["run.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("run_id", "level", "chunk"),
    )
    conn = op.get_bind()
    runs = conn.execute(sa.select(legacy_rows.SAMPLE.c.run_id).distinct()).scalars().all()
    for run_id in runs:
        for steps, batch in legacy_rows.iter_batches(conn, run_id=run_id):
            # a run may have gaps (a batch that never committed): store each contiguous part
            cuts = np.flatnonzero(np.diff(steps) != 1) + 1
            for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, steps.size], strict=True):
                sample_blocks.insert_samples(
                    conn, run_id=run_id, start_step=int(steps[lo]), batch=batch[lo:hi]
                )
        sample_blocks.seal_open_blocks(conn, run_id=run_id)
    with op.batch_alter_table("sample", schema=None) as batch_op:
        batch_op.drop_index("ix_sample_run_id_step")
    op.drop_table("sample")


def downgrade() -> None:
    op.create_table(
        "sample",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("step", sa.Integer(), nullable=False),
        sa.Column("bellow", sa.Integer(), nullable=False),
        *(sa.Column(name, sa.Float(), nullable=False) for name in SIGNALS),
        sa.ForeignKeyConstraint(["run_id"], ["run.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("sample", schema=None) as batch_op:
        batch_op.create_index("ix_sample_run_id_step", ["run_id", "step"], unique=False)
    conn = op.get_bind()
    table = sample_blocks.TABLE
    runs = conn.execute(sa.select(table.c.run_id).distinct()).scalars().all()
    for run_id in runs:
        for start, values in sample_reads.iter_blocks(conn, run_id=run_id, signals=SIGNALS):
            batch = np.concatenate([values[name] for name in SIGNALS], axis=1)
            legacy_rows.insert_rows(conn, run_id=run_id, start_step=start, batch=batch)
    op.drop_table("sample_envelope")
    op.drop_table("sample_block")
