"""The type of every answer the client reads, by operation and status: the routes' own response
models (backend.api.public, backend.api.schemas, the study estimate), imported, not declared
again. tests/unit/client/test_drift.py holds each entry to the app's OpenAPI document and each
route's `response_model`, so the two cannot drift apart; the transport validates every JSON
answer with the entry of its (method, route, status)."""

from __future__ import annotations

from typing import Any

from backend.api.public import (
    CalibrationPublic,
    EstopPublic,
    EventPublic,
    GainsApplied,
    GainsSentPublic,
    HistoryTrimmed,
    HoldContinued,
    JobPublic,
    ModeApplied,
    PauseAsked,
    PointRunPublic,
    ProtocolPublic,
    QueueAdded,
    QueueCleared,
    QueueHistory,
    QueueItemPublic,
    QueuePublic,
    RigProfilePublic,
    RunPublic,
    RunsPublic,
    StudiesPublic,
    StudyPublic,
)
from backend.api.schemas import AlarmsPublic, ComparePublic, SamplesPublic, StatusPublic
from backend.studies.estimate import StudyEstimate

Json = dict[str, Any]

#: (method, route, status) -> the type its JSON answer validates as. Routes whose answer is a
#: file (CSV, Parquet) or nothing (204) are in FILES and EMPTY instead.
RESPONSES: dict[tuple[str, str, int], Any] = {
    ("GET", "/api/health", 200): dict[str, str],
    ("GET", "/api/status", 200): StatusPublic,
    ("GET", "/api/config/defaults", 200): Json,
    ("GET", "/api/objects", 200): Json,
    ("POST", "/api/runs", 201): RunPublic,
    ("GET", "/api/runs", 200): RunsPublic,
    ("GET", "/api/runs/{run_id}", 200): RunPublic,
    ("POST", "/api/runs/{run_id}/stop", 200): RunPublic,
    ("PUT", "/api/runs/{run_id}/admittance", 200): GainsApplied,
    ("PUT", "/api/runs/{run_id}/mode", 200): ModeApplied,
    ("POST", "/api/runs/{run_id}/continue", 200): HoldContinued,
    ("POST", "/api/runs/{run_id}/pause", 200): PauseAsked,
    ("POST", "/api/runs/{run_id}/resume", 200): PauseAsked,
    ("GET", "/api/runs/{run_id}/metrics", 200): Any,
    ("GET", "/api/runs/{run_id}/events", 200): list[EventPublic],
    ("POST", "/api/runs/{run_id}/replay", 201): RunPublic,
    ("GET", "/api/runs/{run_id}/difference", 200): Json,
    ("GET", "/api/runs/{run_id}/samples", 200): SamplesPublic,
    ("GET", "/api/runs/{run_id}/twin", 200): Json,
    ("GET", "/api/events", 200): list[EventPublic],
    ("GET", "/api/alarms", 200): AlarmsPublic,
    ("POST", "/api/alarms/ack", 200): AlarmsPublic,
    ("POST", "/api/estop", 200): EstopPublic,
    ("GET", "/api/compare", 200): ComparePublic,
    ("GET", "/api/calibrations", 200): list[CalibrationPublic],
    ("POST", "/api/calibrations", 201): CalibrationPublic,
    ("GET", "/api/calibrations/{calibration_id}", 200): CalibrationPublic,
    ("GET", "/api/profiles", 200): list[RigProfilePublic],
    ("POST", "/api/profiles", 202): JobPublic,
    ("GET", "/api/profiles/compare", 200): Json,
    ("GET", "/api/profiles/{profile_id}", 200): RigProfilePublic,
    ("GET", "/api/jobs/{job_id}", 200): JobPublic,
    ("GET", "/api/protocols", 200): Json,
    ("POST", "/api/protocols", 201): ProtocolPublic,
    ("GET", "/api/protocols/preview", 200): Json,
    ("POST", "/api/protocols/preview", 200): Json,
    ("GET", "/api/protocols/{protocol_id}", 200): ProtocolPublic,
    ("POST", "/api/studies", 201): StudyPublic,
    ("POST", "/api/studies", 200): StudyEstimate,
    ("GET", "/api/studies", 200): StudiesPublic,
    ("GET", "/api/studies/{study_id}", 200): StudyPublic,
    ("GET", "/api/studies/{study_id}/points", 200): list[Json],
    ("POST", "/api/studies/{study_id}/stop", 200): StudyPublic,
    ("POST", "/api/studies/{study_id}/points/{point_index}/run", 200): PointRunPublic,
    ("POST", "/api/studies/{study_id}/apply", 200): GainsSentPublic,
    ("GET", "/api/queue", 200): QueuePublic,
    ("POST", "/api/queue/items", 201): QueueAdded,
    ("DELETE", "/api/queue/items", 200): QueueCleared,
    ("PATCH", "/api/queue/items/{uid}", 200): QueueItemPublic,
    ("POST", "/api/queue/items/{uid}/move", 200): QueuePublic,
    ("POST", "/api/queue/start", 200): QueuePublic,
    ("POST", "/api/queue/stop", 200): QueuePublic,
    ("DELETE", "/api/queue/stop", 200): QueuePublic,
    ("GET", "/api/queue/history", 200): QueueHistory,
    ("DELETE", "/api/queue/history", 200): HistoryTrimmed,
    ("POST", "/api/queue/history/{uid}/requeue", 201): QueueItemPublic,
}

#: Operations whose answer is a file, streamed or read as bytes.
FILES = {
    ("GET", "/api/runs/{run_id}/samples.csv"),
    ("GET", "/api/runs/{run_id}/samples.parquet"),
    ("GET", "/api/studies/{study_id}/points.csv"),
    ("GET", "/api/studies/{study_id}/points.parquet"),
}

#: Operations that answer 204 with no body.
EMPTY = {
    ("DELETE", "/api/runs/{run_id}"),
    ("DELETE", "/api/calibrations/{calibration_id}"),
    ("DELETE", "/api/profiles/{profile_id}"),
    ("DELETE", "/api/protocols/{protocol_id}"),
    ("DELETE", "/api/studies/{study_id}"),
    ("DELETE", "/api/queue/items/{uid}"),
}
