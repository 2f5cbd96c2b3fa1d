"""Alarm acknowledgements: alarm_ack, who acknowledged which alarm and when, so every browser
shows the same alarms. An alarm is an event of an alarm kind (event_id) or a run that ended
abnormally without one (run_id); each is acknowledged once (unique), and an acknowledgement
goes with its event or run (ON DELETE CASCADE).

Revision ID: 0005_acks
Revises: 0004_sample_blocks
Create Date: 2026-12-16 04:44:19.012666
"""

from collections.abc import Sequence

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision: str = "0005_acks"
down_revision: str | None = "0004_sample_blocks"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "alarm_ack",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("event_id", sa.Integer(), nullable=True),
        sa.Column("run_id", sa.Integer(), nullable=True),
        sa.Column("operator", sqlmodel.sql.sqltypes.AutoString(length=200), nullable=False),
        sa.Column("acked_at", sqlmodel.sql.sqltypes.UTCDateTime(), nullable=False),
        sa.ForeignKeyConstraint(
            ["event_id"], ["event.id"], name="fk_alarm_ack_event_id", ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["run_id"], ["run.id"], name="fk_alarm_ack_run_id", ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id"),
        sa.UniqueConstraint("event_id"),
        sa.UniqueConstraint("run_id"),
    )


def downgrade() -> None:
    op.drop_table("alarm_ack")
