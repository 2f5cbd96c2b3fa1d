"""What the API answers, as plain pydantic models: the shapes the routes declare as their
`response_model` and `antrum.client` returns, one definition for both.

The tables stay in backend.db.models (SQLModel); their public shapes are here so that a client
can import them without SQLModel, SQLAlchemy or FastAPI (tests/unit/test_layering.py checks
it). `from_attributes` lets a route validate a table row straight into its public shape.
Responses restate the text columns without input limits: a stored value never breaks them.

API_VERSION is the one constant `GET /api/status` reports as `api_version`; the client
compares it with its own (they are the same constant when both come from one checkout). Raise
its major number when a change would break a client (a field removed or renamed, a meaning
changed), its minor number when something is added.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from backend.studies.estimate import StudyEstimate

#: The version of this API (module docstring): "major.minor".
API_VERSION = "1.0"

_ROWS = ConfigDict(from_attributes=True)


class RunPublic(BaseModel):
    """A run: its name, who ran it, its object and mode, its status and why, its RunConfig
    (`config`) and metrics once ended, its times (UTC), its stored control steps (`n_samples`,
    counted at its end), and the run it replays (`source_run_id`)."""

    model_config = _ROWS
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
    #: Some samples could not be kept (the run's `gap` events say which steps and why).
    data_incomplete: bool
    source_run_id: int | None = None
    #: Admittance on (true) or off after each live change of mode or gains made while the run
    #: ran, in order (`config` holds how it started); empty when none was made.
    admittance_changes: list[bool] = Field(default_factory=list)


class RunsPublic(BaseModel):
    data: list[RunPublic]
    count: int


class EventPublic(BaseModel):
    """Something that happened: its run time (s; None outside a run), kind (gain, mode, stop,
    estop, safety, fault, gap, step, continue, ...), message, run, wall time and data."""

    model_config = _ROWS
    t_s: float | None = None
    kind: str
    message: str
    id: int
    run_id: int | None
    wall_time: datetime
    data: dict[str, Any] | None


class CalibrationPublic(BaseModel):
    model_config = _ROWS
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


class RigProfilePublic(BaseModel):
    """An identified rig: per-bellow parameters with their sources and 95 % intervals
    (`identification`), the declared delay (s), the rate (Hz) and the run it came from."""

    model_config = _ROWS
    name: str
    notes: str
    id: int
    created_at: datetime
    source_run_id: int | None
    rate_hz: float
    delay_s: float
    identification: dict[str, Any] | None


class ProtocolPublic(BaseModel):
    """A saved protocol version: its steps (backend.runconfig.protocol.ProtocolSteps)."""

    model_config = _ROWS
    name: str
    notes: str
    id: int
    created_at: datetime
    version: int
    compressed: bool
    steps: list[dict[str, Any]] | None
    suspension: dict[str, Any] | None


class StudyPublic(BaseModel):
    """A study: its spec and state; `estimate` (its size and expected run time on this
    service's cluster) on GET /api/studies/{id} and POST; `summary` (progress, scenarios,
    fronts, recommendation) on GET /api/studies/{id}."""

    model_config = _ROWS
    id: int
    name: str
    status: str
    reason: str
    owner: str
    cluster: str
    n_points: int
    n_done: int
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None
    software_version: str
    spec: dict[str, Any] | None
    estimate: StudyEstimate | None = None
    summary: dict[str, Any] | None = None


class StudiesPublic(BaseModel):
    data: list[StudyPublic]
    count: int


class EstopPublic(BaseModel):
    """POST /api/estop: what really happened (backend.runs.estop.EstopResult).

    vent_confirmed: the worker reported that rig.vent() returned (False with outcome `no_rig`
    when no rig was open: nothing was vented); worker_killed: it did not confirm in time and
    was killed; elapsed_ms from the request to the answer; the aborted run (None: none was
    live); received_unix_s: when the handler got the request (time.time())."""

    vent_confirmed: bool
    worker_killed: bool
    elapsed_ms: float
    run_id: int | None
    rig: str
    outcome: str = Field(
        description="vented, no_rig, vent_failed, killed, worker_dead, no_worker or worker_starting"
    )
    message: str
    aborted_run_id: int | None
    received_unix_s: float


class JobPublic(BaseModel):
    """A twin-process job (GET /api/jobs/{id}): state queued, running, done or failed,
    progress 0..1, its message, its error, and its result once done."""

    id: str
    kind: str
    state: str
    progress: float
    message: str
    error: str | None
    result: Any = None


class GainsApplied(BaseModel):
    """PUT /api/runs/{id}/admittance: the gains sent to the live run (SI), their ramp (s;
    None: the run's) and whether the law was turned on or off (None: unchanged)."""

    run_id: int
    gains: dict[str, Any]
    ramp_s: float | None
    enabled: bool | None


class ModeApplied(BaseModel):
    """PUT /api/runs/{id}/mode: the mode and wave sent to the live run, with its admittance."""

    run_id: int
    mode: str
    trajectory: dict[str, Any]
    admittance_enabled: bool


class HoldContinued(BaseModel):
    """POST /api/runs/{id}/continue: the hold continued (its step's name and index)."""

    run_id: int
    continued: str
    index: int


class GainsSentPublic(BaseModel):
    """POST /api/studies/{id}/apply: the candidate whose gains went to the live run."""

    run_id: int
    study_id: int
    candidate: int
    gains: dict[str, Any]


class PointRunPublic(BaseModel):
    """POST /api/studies/{id}/points/{i}/run: the run made from the point."""

    study_id: int
    point_index: int
    run_id: int


class PauseAsked(BaseModel):
    """POST /api/runs/{id}/pause and /resume: what was asked of the live run (the worker's
    `suspend` or `resume` event, or an `error` event, says what it did)."""

    run_id: int
    asked: str


class QueueItemPublic(BaseModel):
    """One queue item: its uid, name, key, status (queued, running, or how it ended), reason,
    the run it made, the request, and when it was added, started and ended."""

    uid: str
    name: str
    key: str | None
    status: str
    reason: str
    run_id: int | None
    request: dict[str, Any] | None
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None


class QueuePublic(BaseModel):
    """GET /api/queue: the state (idle or running), a pending stop, the failure mode, why it
    last stopped, the change token, the running item, the queued ones in order, and how many
    ended ones the history keeps."""

    state: str
    stop_pending: bool
    on_failure: str
    reason: str
    token: int
    current: QueueItemPublic | None
    items: list[QueueItemPublic]
    history_count: int


class QueueAdded(QueuePublic):
    """POST /api/queue/items: the items of the request (an existing one for a key seen
    before), then the queue."""

    added: list[QueueItemPublic]


class QueueCleared(QueuePublic):
    """DELETE /api/queue/items: how many queued items went, then the queue."""

    removed: int


class QueueHistory(BaseModel):
    """GET /api/queue/history: the ended items, the last first, and how many there are."""

    count: int
    items: list[QueueItemPublic]


class HistoryTrimmed(BaseModel):
    """DELETE /api/queue/history: how many ended items went, and how many are left."""

    removed: int
    count: int
