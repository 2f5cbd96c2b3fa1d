"""The run queue's tables: `queue_item` (one row per request queued, kept as history once it
ran) and `queue_state` (one row: running or not, the pending stop, the failure mode, and a
version that every change raises, the queue's change token).

An item is `queued` (position orders them), `running` (its run_id set), or ended with an exit
status: a run's status (`completed`, `stopped`, `aborted`, `failed`, `interrupted`), or
`refused` (it failed its check just before it started: a profile deleted meanwhile).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, Column, ForeignKey, Integer
from sqlmodel import Field, SQLModel

from backend.db.models import NEVER_REUSED, utc_now

ITEM_STATUSES = (
    "queued", "running", "completed", "stopped", "aborted", "failed", "interrupted", "refused",
)  # fmt: skip
#: An item that ended this way stops a queue in `stop` mode (the default).
FAILED_STATUSES = ("aborted", "failed", "interrupted", "refused")
QUEUE_STATES = ("idle", "running")
ON_FAILURE = ("stop", "continue")


class QueueItem(SQLModel, table=True):
    __tablename__ = "queue_item"
    __table_args__ = NEVER_REUSED

    id: int | None = Field(default=None, primary_key=True)
    uid: str = Field(max_length=32, unique=True)
    #: A client's key: adding with a key already present adds nothing (idempotent).
    key: str | None = Field(default=None, max_length=200, unique=True)
    name: str = Field(default="", max_length=200)
    request: dict[str, Any] | None = Field(default=None, sa_column=Column(JSON, nullable=True))
    status: str = Field(default="queued", max_length=16, index=True)
    position: float = 0.0
    reason: str = Field(default="", max_length=2000)
    run_id: int | None = Field(
        default=None,
        sa_column=Column(
            Integer,
            ForeignKey("run.id", ondelete="SET NULL", name="fk_queue_item_run_id"),
            nullable=True,
        ),
    )
    created_at: datetime = Field(default_factory=utc_now)
    started_at: datetime | None = None
    ended_at: datetime | None = None


class QueueState(SQLModel, table=True):
    __tablename__ = "queue_state"

    id: int | None = Field(default=None, primary_key=True)
    state: str = Field(default="idle", max_length=16)
    stop_pending: bool = False
    on_failure: str = Field(default="stop", max_length=16)
    #: Why the queue last stopped by itself (a failed item, an e-stop, a restart), "" if not.
    reason: str = Field(default="", max_length=2000)
    version: int = 0
    updated_at: datetime = Field(default_factory=utc_now)
