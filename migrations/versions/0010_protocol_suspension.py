"""A saved protocol's own suspension policy: `protocol.suspension` (JSON, null: the lab's).

Revision ID: 0010_protocol_suspension
Revises: 0009_queue
Create Date: 2026-12-25 16:00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0010_protocol_suspension"
down_revision: str | None = "0009_queue"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("protocol") as batch:
        batch.add_column(sa.Column("suspension", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("protocol") as batch:
        batch.drop_column("suspension")
