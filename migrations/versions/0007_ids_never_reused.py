"""Ids are never reused: run, event, calibration, rig_profile, study and alarm_ack become
AUTOINCREMENT tables on SQLite (backend.db.models.NEVER_REUSED). Without it SQLite gives a new
row the highest rowid + 1, so a run made after the newest run was deleted took the deleted run's
id, and a cached twin keyed by it answered with the deleted run's overlay.

Each table is copied into its AUTOINCREMENT form (batch mode, foreign keys off: migrations/env.py),
its rows and ids kept; SQLite's sequence then starts at the highest id there is. Other databases
never reuse a serial's values: nothing to do there.

Revision ID: 0007_ids_never_reused
Revises: 0006_studies
Create Date: 2026-12-25 06:20:00
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0007_ids_never_reused"
down_revision: str | None = "0006_studies"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TABLES = ("run", "event", "calibration", "rig_profile", "study", "alarm_ack")


def _recreate(autoincrement: bool) -> None:
    if op.get_bind().dialect.name != "sqlite":
        return
    for table in TABLES:
        with op.batch_alter_table(
            table, recreate="always", table_kwargs={"sqlite_autoincrement": autoincrement}
        ):
            pass


def upgrade() -> None:
    _recreate(True)


def downgrade() -> None:
    _recreate(False)
