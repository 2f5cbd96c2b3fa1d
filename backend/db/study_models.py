"""The tables of gain studies: `study` (its spec, state and progress) and `study_point` (one row
per point, keyed by study and point index, so a point is stored once however often it runs).

Rows of every point are written when the point is planned (status `pending`, its RunConfig
filled in) and completed once, by an update that only touches a pending row: a result that
arrives twice (a task re-run after its worker died, a resumed study) cannot count twice, and
`n_done` is recounted from the rows, never incremented.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, Column, ForeignKey, Integer
from sqlmodel import Field, SQLModel

from backend.db.models import NEVER_REUSED, utc_now

STUDY_STATUSES = ("pending", "running", "completed", "stopped", "failed")
LIVE_STUDY_STATUSES = ("pending", "running")
#: Who runs a study: the service (resumed at its start-up) or an `antrum study` command.
STUDY_OWNERS = ("service", "cli")


def _json() -> Any:
    return Field(default=None, sa_column=Column(JSON, nullable=True))


class Study(SQLModel, table=True):
    """A study: its spec (backend.studies.spec), state, and figures of its execution."""

    __tablename__ = "study"
    __table_args__ = NEVER_REUSED

    id: int | None = Field(default=None, primary_key=True)
    name: str = Field(default="", max_length=200)
    status: str = Field(default="pending", max_length=16, index=True)
    reason: str = Field(default="", max_length=2000)
    owner: str = Field(default="service", max_length=16)
    spec: dict[str, Any] | None = _json()
    #: The service's defaults the points are resolved with (backend.runconfig.resolve).
    defaults: dict[str, Any] | None = _json()
    #: Where its points ran: "local" (a LocalCluster of n workers) or the scheduler's address.
    cluster: str = Field(default="", max_length=300)
    n_points: int = 0
    n_done: int = 0
    created_at: datetime = Field(default_factory=utc_now)
    started_at: datetime | None = None
    ended_at: datetime | None = None
    software_version: str = Field(default="", max_length=64)


class StudyPoint(SQLModel, table=True):
    """One point: a baseline (admittance off, candidate None) or a candidate in a scenario.

    params: the candidate's varied values (SI); config: the point's RunConfig; metrics: every
    bellow-averaged metric (SI) at force_threshold_n (its scenario's baseline's); the change
    columns are in % against that baseline; run_id: the run made from it on demand, if any.
    """

    __tablename__ = "study_point"

    study_id: int = Field(
        sa_column=Column(
            Integer, ForeignKey("study.id", ondelete="CASCADE"), primary_key=True, nullable=False
        )
    )
    point_index: int = Field(primary_key=True)
    candidate: int | None = None
    scenario: int = 0
    generation: int | None = None
    params: dict[str, Any] | None = _json()
    config: dict[str, Any] | None = _json()
    status: str = Field(default="pending", max_length=16)
    reason: str = Field(default="", max_length=2000)
    metrics: dict[str, Any] | None = _json()
    force_threshold_n: float | None = None
    mean_force_n: float | None = None
    peak_force_n: float | None = None
    tracking_rms_m: float | None = None
    mean_force_change_pct: float | None = None
    peak_force_change_pct: float | None = None
    spectral_radius: float | None = None
    batched: bool | None = None
    worker: str = Field(default="", max_length=300)
    cpu_s: float | None = None
    sim_s: float | None = None
    finished_at: datetime | None = None
    run_id: int | None = Field(
        default=None,
        sa_column=Column(
            Integer,
            ForeignKey("run.id", ondelete="SET NULL", name="fk_study_point_run_id"),
            nullable=True,
        ),
    )
