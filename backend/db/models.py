"""Tables, in the Base / table family of the FastAPI template (their Public shapes, which the
API answers and antrum.client returns, are plain pydantic models in backend.api.public).

`run` holds one experiment, its RunConfig (and whether its data are complete, and the run it
replays); `sample_block` its samples, a block of control steps a row with one packed array per
signal (SI units), and `sample_envelope` their multi-resolution min/max; `event` what happened
during a run (gain and mode changes, safety trips, faults, operator actions, gaps in its data);
`calibration` a stored three-phase fit; `rig_profile` an identified rig.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import JSON, Column, ForeignKey, Integer, LargeBinary, UniqueConstraint
from sqlmodel import Field, SQLModel

# A run's statuses are defined with the configuration (a client reads them without SQLModel);
# the tables' users import them from here too.
from backend.runconfig.model import LIVE_STATUSES as LIVE_STATUSES
from backend.runconfig.model import RUN_STATUSES as RUN_STATUSES


def utc_now() -> datetime:
    return datetime.now(UTC)


def _json(nullable: bool = True) -> Any:
    return Field(default=None, sa_column=Column(JSON, nullable=nullable))


#: SQLite reuses the highest rowid after a delete unless the table is AUTOINCREMENT: a new run
#: would then take a deleted run's id, and anything keyed by it (a cached twin, a file, a link
#: in a browser) would show the deleted run's data. Ids are never reused (migration 0007).
NEVER_REUSED = {"sqlite_autoincrement": True}


class RunBase(SQLModel):
    name: str = Field(default="", max_length=200)
    operator: str = Field(default="", max_length=200)
    notes: str = Field(default="", max_length=10_000)
    object: str = Field(max_length=200)
    mode: str = Field(max_length=32)


class Run(RunBase, table=True):
    __table_args__ = NEVER_REUSED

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
    #: The run this one replays (None for a run of its own); it may outlive that run (no foreign
    #: key: see migration 0003_run_config).
    source_run_id: int | None = None


def _blob() -> Any:
    return Field(sa_column=Column(LargeBinary, nullable=False))


class SampleBlock(SQLModel, table=True):
    """Up to BLOCK_STEPS contiguous control steps of one run, one packed blob per signal.

    Each blob is `backend.storage.codec`'s encoding of that signal over the block's steps
    start_step .. start_step + n_steps − 1 (t_s (n, 1), each field (n, 5), SI units); `summary`
    holds the block's metric sums (`backend.storage.block_summary`). t_first_s / t_last_s are the
    block's first and last sample times, so time windows select blocks without decoding.
    """

    __tablename__ = "sample_block"

    run_id: int = Field(
        sa_column=Column(
            Integer, ForeignKey("run.id", ondelete="CASCADE"), primary_key=True, nullable=False
        )
    )
    start_step: int = Field(primary_key=True)
    n_steps: int
    t_first_s: float
    t_last_s: float
    t_s: bytes = _blob()
    ref_m: bytes = _blob()
    admit_ref_m: bytes = _blob()
    disp_m: bytes = _blob()
    vel_m_s: bytes = _blob()
    force_n: bytes = _blob()
    pressure_cmd_pa: bytes = _blob()
    pressure_pa: bytes = _blob()
    summary: bytes = _blob()


class SampleEnvelope(SQLModel, table=True):
    """Min/max of every batch column over buckets of 64·4^level steps, ENVELOPE_CHUNK buckets a
    row (`backend.storage.envelope`): bucket b of a level covers steps b·size .. (b + 1)·size −
    1."""

    __tablename__ = "sample_envelope"

    run_id: int = Field(
        sa_column=Column(
            Integer, ForeignKey("run.id", ondelete="CASCADE"), primary_key=True, nullable=False
        )
    )
    level: int = Field(primary_key=True)
    chunk: int = Field(primary_key=True)
    data: bytes = _blob()


class EventBase(SQLModel):
    t_s: float | None = None
    kind: str = Field(max_length=32)
    message: str = Field(default="", max_length=2000)


class Event(EventBase, table=True):
    __table_args__ = NEVER_REUSED

    id: int | None = Field(default=None, primary_key=True)
    run_id: int | None = Field(
        default=None,
        sa_column=Column(
            Integer, ForeignKey("run.id", ondelete="CASCADE"), nullable=True, index=True
        ),
    )
    wall_time: datetime = Field(default_factory=utc_now)
    data: dict[str, Any] | None = _json()


class CalibrationBase(SQLModel):
    name: str = Field(max_length=200)
    source: str = Field(max_length=200)


class Calibration(CalibrationBase, table=True):
    __table_args__ = NEVER_REUSED

    id: int | None = Field(default=None, primary_key=True)
    created_at: datetime = Field(default_factory=utc_now)
    params: dict[str, Any] | None = _json()
    contact_m: list[float] | None = _json()
    r2: dict[str, Any] | None = _json()
    n_points: int = 0
    fit: dict[str, Any] | None = _json()
    curve: dict[str, Any] | None = _json()


class RigProfileBase(SQLModel):
    name: str = Field(max_length=200)
    notes: str = Field(default="", max_length=10_000)


class RigProfile(RigProfileBase, table=True):
    """A lab's own bellows as identified from a run (controller.identification.rig_profile):
    per-bellow parameters with their sources and intervals, the declared delay, and the run it came
    from."""

    __tablename__ = "rig_profile"
    __table_args__ = NEVER_REUSED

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


class AlarmAck(SQLModel, table=True):
    """Who acknowledged an alarm, and when. An alarm is an event of an alarm kind (event_id) or
    a run that ended abnormally without one (run_id): exactly one of the two is set, and each
    is acknowledged once (backend.runs.alarms)."""

    __tablename__ = "alarm_ack"
    __table_args__ = NEVER_REUSED

    id: int | None = Field(default=None, primary_key=True)
    event_id: int | None = Field(
        default=None,
        sa_column=Column(
            Integer,
            ForeignKey("event.id", ondelete="CASCADE", name="fk_alarm_ack_event_id"),
            nullable=True,
            unique=True,
        ),
    )
    run_id: int | None = Field(
        default=None,
        sa_column=Column(
            Integer,
            ForeignKey("run.id", ondelete="CASCADE", name="fk_alarm_ack_run_id"),
            nullable=True,
            unique=True,
        ),
    )
    operator: str = Field(max_length=200)
    acked_at: datetime = Field(default_factory=utc_now)


class ProtocolBase(SQLModel):
    name: str = Field(max_length=200)
    notes: str = Field(default="", max_length=10_000)


class StoredProtocol(ProtocolBase, table=True):
    """A saved protocol (backend.runconfig.protocol.ProtocolSteps): one row per version, a
    save under a name that exists being its next version. A run copies the steps it plays, so
    a version may be deleted without losing what any run did."""

    __tablename__ = "protocol"
    __table_args__ = (
        UniqueConstraint("name", "version", name="uq_protocol_name_version"),
        NEVER_REUSED,
    )

    id: int | None = Field(default=None, primary_key=True)
    created_at: datetime = Field(default_factory=utc_now)
    version: int = 1
    compressed: bool = False
    steps: list[dict[str, Any]] | None = _json()
    #: Its own suspension policy (fields of a run's `suspension`); None: the lab's.
    suspension: dict[str, Any] | None = _json()
