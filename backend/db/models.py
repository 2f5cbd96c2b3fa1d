"""Tables and their public shapes, in the Base / table / Public family of the FastAPI template.

`run` holds one experiment and its resolved configuration (and whether its data are complete);
`sample` one row per bellow per control step (SI units); `event` what happened during a run
(gain and mode changes, safety trips, faults, operator actions, gaps in its data);
`calibration` a stored three-phase fit.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import JSON, Column, ForeignKey, Index, Integer
from sqlmodel import Field, SQLModel

RUN_STATUSES = ("pending", "running", "completed", "stopped", "aborted", "failed", "interrupted")
LIVE_STATUSES = ("pending", "running")


def utc_now() -> datetime:
    return datetime.now(UTC)


def _json(nullable: bool = True) -> Any:
    return Field(default=None, sa_column=Column(JSON, nullable=nullable))


class RunBase(SQLModel):
    name: str = Field(default="", max_length=200)
    operator: str = Field(default="", max_length=200)
    notes: str = Field(default="", max_length=10_000)
    object: str = Field(max_length=200)
    mode: str = Field(max_length=32)


class Run(RunBase, table=True):
    id: int | None = Field(default=None, primary_key=True)
    status: str = Field(default="pending", max_length=16, index=True)
    reason: str = Field(default="", max_length=2000)
    config: dict[str, Any] | None = _json()
    metrics: dict[str, Any] | None = _json()
    created_at: datetime = Field(default_factory=utc_now)
    started_at: datetime | None = None
    ended_at: datetime | None = None
    n_samples: int = 0
    software_version: str = Field(default="", max_length=64)
    #: Some samples could not be kept (see the run's `gap` events for which steps and why).
    data_incomplete: bool = Field(default=False, sa_column_kwargs={"server_default": "0"})
    #: The run this one replays (None for a run of its own, or when that run was deleted).
    source_run_id: int | None = Field(
        default=None,
        sa_column=Column(
            Integer,
            ForeignKey("run.id", ondelete="SET NULL", name="fk_run_source_run_id"),
            nullable=True,
        ),
    )


class RunPublic(RunBase):
    # Responses restate the text columns without input limits: a stored value never breaks them.
    name: str
    operator: str
    notes: str
    object: str
    mode: str
    id: int
    status: str
    reason: str
    config: dict[str, Any] | None
    metrics: dict[str, Any] | None
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None
    n_samples: int
    software_version: str
    data_incomplete: bool
    source_run_id: int | None = None


class RunsPublic(SQLModel):
    data: list[RunPublic]
    count: int


class Sample(SQLModel, table=True):
    """One bellow at one control step; `step` counts control periods from the run's start."""

    __table_args__ = (Index("ix_sample_run_id_step", "run_id", "step"),)

    id: int | None = Field(default=None, primary_key=True)
    run_id: int = Field(
        sa_column=Column(Integer, ForeignKey("run.id", ondelete="CASCADE"), nullable=False)
    )
    step: int
    bellow: int
    t_s: float
    ref_m: float
    admit_ref_m: float
    disp_m: float
    vel_m_s: float
    force_n: float
    pressure_cmd_pa: float
    pressure_pa: float


class EventBase(SQLModel):
    t_s: float | None = None
    kind: str = Field(max_length=32)
    message: str = Field(default="", max_length=2000)


class Event(EventBase, table=True):
    id: int | None = Field(default=None, primary_key=True)
    run_id: int | None = Field(
        default=None,
        sa_column=Column(
            Integer, ForeignKey("run.id", ondelete="CASCADE"), nullable=True, index=True
        ),
    )
    wall_time: datetime = Field(default_factory=utc_now)
    data: dict[str, Any] | None = _json()


class EventPublic(EventBase):
    kind: str
    message: str
    id: int
    run_id: int | None
    wall_time: datetime
    data: dict[str, Any] | None


class CalibrationBase(SQLModel):
    name: str = Field(max_length=200)
    source: str = Field(max_length=200)


class Calibration(CalibrationBase, table=True):
    id: int | None = Field(default=None, primary_key=True)
    created_at: datetime = Field(default_factory=utc_now)
    params: dict[str, Any] | None = _json()
    contact_m: list[float] | None = _json()
    r2: dict[str, Any] | None = _json()
    n_points: int = 0
    fit: dict[str, Any] | None = _json()
    curve: dict[str, Any] | None = _json()


class CalibrationPublic(CalibrationBase):
    name: str
    source: str
    id: int
    created_at: datetime
    params: dict[str, Any] | None
    contact_m: list[float] | None
    r2: dict[str, Any] | None
    n_points: int
    fit: dict[str, Any] | None
    curve: dict[str, Any] | None


class RigProfileBase(SQLModel):
    name: str = Field(max_length=200)
    notes: str = Field(default="", max_length=10_000)


class RigProfile(RigProfileBase, table=True):
    """A lab's own bellows as identified from a run (controller.rig_profile): per-bellow
    parameters with their sources and intervals, the declared delay, and the run it came from."""

    __tablename__ = "rig_profile"

    id: int | None = Field(default=None, primary_key=True)
    created_at: datetime = Field(default_factory=utc_now)
    source_run_id: int | None = Field(
        default=None,
        sa_column=Column(
            Integer,
            ForeignKey("run.id", ondelete="SET NULL", name="fk_rig_profile_source_run_id"),
            nullable=True,
        ),
    )
    rate_hz: float = 0.0
    delay_s: float = 0.0
    identification: dict[str, Any] | None = _json()


class RigProfilePublic(RigProfileBase):
    name: str
    notes: str
    id: int
    created_at: datetime
    source_run_id: int | None
    rate_hz: float
    delay_s: float
    identification: dict[str, Any] | None
