"""The run queue: `queue_item` (queued requests and their history) and `queue_state`.

Revision ID: 0009_queue
Revises: 0008_protocols
Create Date: 2026-12-25 13:00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision: str = "0009_queue"
down_revision: str | None = "0008_protocols"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_TEXT = sqlmodel.sql.sqltypes.AutoString
_TIME = sqlmodel.sql.sqltypes.UTCDateTime


def upgrade() -> None:
    op.create_table(
        "queue_item",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("uid", _TEXT(length=32), nullable=False),
        sa.Column("key", _TEXT(length=200), nullable=True),
        sa.Column("name", _TEXT(length=200), nullable=False),
        sa.Column("request", sa.JSON(), nullable=True),
        sa.Column("status", _TEXT(length=16), nullable=False),
        sa.Column("position", sa.Float(), nullable=False),
        sa.Column("reason", _TEXT(length=2000), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=True),
        sa.Column("created_at", _TIME(), nullable=False),
        sa.Column("started_at", _TIME(), nullable=True),
        sa.Column("ended_at", _TIME(), nullable=True),
        sa.ForeignKeyConstraint(
            ["run_id"], ["run.id"], name="fk_queue_item_run_id", ondelete="SET NULL"
        ),
        sa.PrimaryKeyConstraint("id"),
        sa.UniqueConstraint("uid"),
        sa.UniqueConstraint("key"),
        sqlite_autoincrement=True,
    )
    op.create_index("ix_queue_item_status", "queue_item", ["status"])
    op.create_table(
        "queue_state",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("state", _TEXT(length=16), nullable=False),
        sa.Column("stop_pending", sa.Boolean(), nullable=False),
        sa.Column("on_failure", _TEXT(length=16), nullable=False),
        sa.Column("reason", _TEXT(length=2000), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("updated_at", _TIME(), nullable=False),
        sa.PrimaryKeyConstraint("id"),
    )


def downgrade() -> None:
    op.drop_table("queue_state")
    op.drop_index("ix_queue_item_status", table_name="queue_item")
    op.drop_table("queue_item")
