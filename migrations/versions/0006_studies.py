"""Gain studies: `study` (spec, state, progress) and `study_point` (one row per point, keyed by
study and point index; a point's run made on demand is kept if the study is deleted, and the
point forgets it if the run is deleted).

Revision ID: 0006_studies
Revises: 0005_acks
Create Date: 2026-12-16 04:32:22.744432
"""

from collections.abc import Sequence

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision: str = "0006_studies"
down_revision: str | None = "0005_acks"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_TEXT = sqlmodel.sql.sqltypes.AutoString
_TIME = sqlmodel.sql.sqltypes.UTCDateTime


def upgrade() -> None:
    op.create_table(
        "study",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", _TEXT(length=200), nullable=False),
        sa.Column("status", _TEXT(length=16), nullable=False),
        sa.Column("reason", _TEXT(length=2000), nullable=False),
        sa.Column("owner", _TEXT(length=16), nullable=False),
        sa.Column("spec", sa.JSON(), nullable=True),
        sa.Column("defaults", sa.JSON(), nullable=True),
        sa.Column("cluster", _TEXT(length=300), nullable=False),
        sa.Column("n_points", sa.Integer(), nullable=False),
        sa.Column("n_done", sa.Integer(), nullable=False),
        sa.Column("created_at", _TIME(), nullable=False),
        sa.Column("started_at", _TIME(), nullable=True),
        sa.Column("ended_at", _TIME(), nullable=True),
        sa.Column("software_version", _TEXT(length=64), nullable=False),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("study", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_study_status"), ["status"], unique=False)
    op.create_table(
        "study_point",
        sa.Column("study_id", sa.Integer(), nullable=False),
        sa.Column("point_index", sa.Integer(), nullable=False),
        sa.Column("candidate", sa.Integer(), nullable=True),
        sa.Column("scenario", sa.Integer(), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=True),
        sa.Column("params", sa.JSON(), nullable=True),
        sa.Column("config", sa.JSON(), nullable=True),
        sa.Column("status", _TEXT(length=16), nullable=False),
        sa.Column("reason", _TEXT(length=2000), nullable=False),
        sa.Column("metrics", sa.JSON(), nullable=True),
        sa.Column("force_threshold_n", sa.Float(), nullable=True),
        sa.Column("mean_force_n", sa.Float(), nullable=True),
        sa.Column("peak_force_n", sa.Float(), nullable=True),
        sa.Column("tracking_rms_m", sa.Float(), nullable=True),
        sa.Column("mean_force_change_pct", sa.Float(), nullable=True),
        sa.Column("peak_force_change_pct", sa.Float(), nullable=True),
        sa.Column("spectral_radius", sa.Float(), nullable=True),
        sa.Column("batched", sa.Boolean(), nullable=True),
        sa.Column("worker", _TEXT(length=300), nullable=False),
        sa.Column("cpu_s", sa.Float(), nullable=True),
        sa.Column("sim_s", sa.Float(), nullable=True),
        sa.Column("finished_at", _TIME(), nullable=True),
        sa.Column("run_id", sa.Integer(), nullable=True),
        sa.ForeignKeyConstraint(
            ["run_id"], ["run.id"], name="fk_study_point_run_id", ondelete="SET NULL"
        ),
        sa.ForeignKeyConstraint(["study_id"], ["study.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("study_id", "point_index"),
    )


def downgrade() -> None:
    op.drop_table("study_point")
    with op.batch_alter_table("study", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_study_status"))
    op.drop_table("study")
