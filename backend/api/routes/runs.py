"""Runs: create and start, list, read, stop, live gains and mode, a protocol's continue,
metrics (whole or by step), events, delete."""

from __future__ import annotations

import time
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Response, status
from sqlalchemy import Engine
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session

from backend.analysis.step_metrics import metrics_by_step
from backend.api.deps import EngineDep, LimitsDep, ManagerDep, RunId, SessionDep, TwinDep
from backend.api.encoded_json import encoded_json
from backend.api.public import (
    EventPublic,
    GainsApplied,
    HoldContinued,
    ModeApplied,
    PauseAsked,
    RunPublic,
    RunsPublic,
)
from backend.api.schemas import AdmittanceUpdate, IsoDatetime, ModeUpdate, StopRequest
from backend.db import crud
from backend.db.models import LIVE_STATUSES, RUN_STATUSES, Run
from backend.runconfig.request import RunCreate, given
from backend.runconfig.resolve import wave_of
from backend.runs.admission import check_gains
from backend.runs.start import start_request
from backend.storage.read_slots import run_heavy
from backend.storage.writer import SampleWriter
from backend.worker.messages import SET_GAINS_FIELDS, SetGains
from controller.laws.admittance import AdmittanceGains
from controller.motion.trajectory import MODE_ADMITTANCE_DEFAULT

router = APIRouter(prefix="/runs", tags=["runs"])


def _get(session: Session, run_id: int) -> Run:
    run = crud.get_run(session, run_id=run_id)
    if run is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"run {run_id} not found")
    return run


@router.post("", status_code=201, response_model=RunPublic)
def create_run(body: RunCreate, session: SessionDep, manager: ManagerDep, limits: LimitsDep) -> Run:
    try:
        return start_request(session, body, limits, manager)
    except ValueError as exc:
        raise HTTPException(422, detail=str(exc)) from exc


@router.get("", response_model=RunsPublic)
async def list_runs(
    engine: EngineDep,
    manager: ManagerDep,
    status_: str | None = Query(None, alias="status", pattern="^(" + "|".join(RUN_STATUSES) + ")$"),
    object_name: str | None = Query(None, alias="object", max_length=200),
    mode: str | None = Query(None, max_length=32),
    operator: str | None = Query(None, max_length=200),
    created_after: Annotated[
        IsoDatetime | None, Query(description="ISO 8601; runs created at or after")
    ] = None,
    created_before: Annotated[
        IsoDatetime | None, Query(description="ISO 8601; runs created before")
    ] = None,
    offset: int = Query(0, ge=0, le=2**31),
    limit: int = Query(100, ge=1, le=1000),
) -> Response:
    """Newest first, with the total count of matches."""
    # Up to 1000 runs with their configurations (2 MB): read and encoded in a heavy-read turn,
    # off the event loop (backend.storage.read_slots, backend.api.encoded_json).
    filters = {
        "status": status_,
        "object_name": object_name,
        "mode": mode,
        "operator": operator,
        "created_after": created_after,
        "created_before": created_before,
        "offset": offset,
        "limit": limit,
    }
    return await run_heavy(_runs_answer, engine, manager.writer, **filters)


def _runs_answer(engine: Engine, writer: SampleWriter, **filters: Any) -> Response:
    """crud.list_runs' page for `filters`, with the total count of matches."""
    with Session(engine) as session:
        runs, count = crud.list_runs(session, **filters)
        return encoded_json({"data": _public(session, runs, writer), "count": count})


#: Said of a run whose end the database has not taken yet (a full disk, a lock).
UNSTORED = "; not stored yet: the database is not taking writes, it will be once it does"


def _public(session: Session, runs: list[Run], writer: SampleWriter) -> list[RunPublic]:
    """The runs as the API shows them, each with its live admittance changes, and as it ended
    when its end waits for the database (the stored row still says it runs)."""
    changes = crud.admittance_changes(session, [int(r.id or 0) for r in runs])
    shown = []
    for r in runs:
        update: dict[str, Any] = {"admittance_changes": changes.get(int(r.id or 0), [])}
        end = writer.unstored_end(int(r.id or 0))
        if end is not None and r.status in LIVE_STATUSES:
            update |= {"status": end.status, "reason": end.reason + UNSTORED}
        shown.append(RunPublic.model_validate(r).model_copy(update=update))
    return shown


@router.get("/{run_id}", response_model=RunPublic)
def read_run(run_id: RunId, session: SessionDep, manager: ManagerDep) -> RunPublic:
    return _public(session, [_get(session, run_id)], manager.writer)[0]


#: How long a stop request waits for the worker to end the run before answering.
STOP_WAIT_S = 2.0


@router.post("/{run_id}/stop", response_model=RunPublic)
def stop_run(
    run_id: RunId, session: SessionDep, manager: ManagerDep, body: StopRequest | None = None
) -> RunPublic:
    """Ask the worker to end the run (recorded as a `stop` event: who, at which run time);
    answers with the run once it has ended (normally within a control period), or as it stands
    after STOP_WAIT_S."""
    _get(session, run_id)
    manager.stop_run(run_id, (body.operator.strip() if body else ""))
    deadline = time.monotonic() + STOP_WAIT_S
    while True:
        session.expire_all()  # read what the writer committed, not this session's cache
        run = _get(session, run_id)
        if run.status not in LIVE_STATUSES or time.monotonic() >= deadline:
            return _public(session, [run], manager.writer)[0]
        time.sleep(0.02)


@router.put("/{run_id}/admittance", response_model=GainsApplied)
def set_admittance(
    run_id: RunId, body: AdmittanceUpdate, session: SessionDep, manager: ManagerDep
) -> GainsApplied:
    _get(session, run_id)
    live = manager.live_run(run_id)
    overrides = body.model_dump(exclude={"enabled", "ramp_s"}, exclude_none=True)
    try:
        new = AdmittanceGains(**overrides)
        check_gains(new, live.rate_hz)
    except (ValueError, TypeError) as exc:
        raise HTTPException(422, detail=f"admittance: {exc}") from exc
    gains = {k: getattr(new, k) for k in SET_GAINS_FIELDS}
    manager.set_gains(SetGains(run_id, **gains, ramp_s=body.ramp_s, enabled=body.enabled))
    return GainsApplied(run_id=run_id, gains=gains, ramp_s=body.ramp_s, enabled=body.enabled)


@router.put("/{run_id}/mode", response_model=ModeApplied)
def set_mode(
    run_id: RunId, body: ModeUpdate, session: SessionDep, manager: ManagerDep
) -> ModeApplied:
    _get(session, run_id)
    manager.live_run(run_id)
    live = manager.live_run(run_id)
    try:
        trajectory = wave_of(body.mode, given(body.trajectory), live.rate_hz)
    except ValueError as exc:
        raise HTTPException(422, detail=str(exc)) from exc
    enabled = body.admittance_enabled
    if enabled is None:
        enabled = MODE_ADMITTANCE_DEFAULT.get(body.mode, body.mode == "custom")
    manager.set_mode(
        run_id, mode=body.mode, trajectory=trajectory.to_dict(), admittance_enabled=enabled
    )
    return ModeApplied(
        run_id=run_id, mode=body.mode, trajectory=trajectory.to_dict(), admittance_enabled=enabled
    )


@router.post("/{run_id}/continue", response_model=HoldContinued)
def continue_run(
    run_id: RunId, session: SessionDep, manager: ManagerDep, body: StopRequest | None = None
) -> HoldContinued:
    """Continue the hold a protocol run waits in (409 when it waits in none): the next step
    starts at the next control step, and a `continue` event records who and when."""
    _get(session, run_id)
    step = manager.continue_hold(run_id, (body.operator.strip() if body else ""))
    return HoldContinued(run_id=run_id, continued=step["step_name"], index=step["index"])


@router.post("/{run_id}/pause", response_model=PauseAsked)
def pause_run(
    run_id: RunId, session: SessionDep, manager: ManagerDep, body: StopRequest | None = None
) -> dict[str, Any]:
    """Suspend the live run: the ring relaxes to rest under control and the run holds,
    `suspended: paused by …`, until POST /api/runs/{id}/resume (or max_hold_s aborts it)."""
    _get(session, run_id)
    manager.pause_run(run_id, (body.operator.strip() if body else ""))
    return {"run_id": run_id, "asked": "pause"}


@router.post("/{run_id}/resume", response_model=PauseAsked)
def resume_run(
    run_id: RunId, session: SessionDep, manager: ManagerDep, body: StopRequest | None = None
) -> dict[str, Any]:
    """Resume a paused run at the start of the cycle it was in (the reference fades in)."""
    _get(session, run_id)
    manager.pause_run(run_id, (body.operator.strip() if body else ""), resume=True)
    return {"run_id": run_id, "asked": "resume"}


@router.get("/{run_id}/metrics")
async def read_metrics(
    run_id: RunId,
    engine: EngineDep,
    by: Annotated[
        str | None, Query(pattern="^step$", description="step: one row per protocol step")
    ] = None,
) -> Any:
    """The run's metrics at its end; by=step: every metric per protocol step (a run without a
    protocol is one step), at the run's own force threshold."""
    with Session(engine) as session:
        run = _get(session, run_id)
        if run.status in LIVE_STATUSES:
            raise HTTPException(
                409, detail=f"run {run_id} is {run.status}: metrics come at its end"
            )
        if run.metrics is None:
            raise HTTPException(404, detail=f"run {run_id} has no metrics stored")
        if by is None:
            return run.metrics  # {"unavailable": why} when they cannot be computed
        if run.config is None:
            raise HTTPException(409, detail=f"run {run_id} has no stored configuration")
        events = crud.list_events(session, run_id=run_id)
        config, threshold = run.config, run.metrics.get("force_threshold_n")
    return await run_heavy(_by_step, engine, run_id, config, events, threshold)


def _by_step(
    engine: Engine, run_id: int, config: dict[str, Any], events: list[Any], threshold: Any
) -> dict[str, Any]:
    with engine.connect() as conn:
        rows = metrics_by_step(
            conn, run_id=run_id, config=config, events=events, threshold_n=threshold
        )
    return {"run_id": run_id, "force_threshold_n": threshold, "steps": rows}


@router.get("/{run_id}/events", response_model=list[EventPublic])
async def read_events(run_id: RunId, engine: EngineDep) -> Response:
    """Every event of the run, oldest first."""
    # A long run with many live changes has thousands: read and encoded in a heavy-read turn.
    return await run_heavy(_events_answer, engine, run_id)


def _events_answer(engine: Engine, run_id: int) -> Response:
    with Session(engine) as session:
        _get(session, run_id)
        events = crud.list_events(session, run_id=run_id)
        return encoded_json([EventPublic.model_validate(e) for e in events])


@router.delete("/{run_id}", status_code=204)
def delete_run(run_id: RunId, session: SessionDep, manager: ManagerDep, twin: TwinDep) -> Response:
    run = _get(session, run_id)
    live = manager.live
    if run.status in LIVE_STATUSES or (live is not None and live.run_id == run_id):
        raise HTTPException(409, detail=f"run {run_id} is live: stop it before deleting it")
    try:
        crud.delete_run(session, run_id=run_id)
    except IntegrityError as exc:  # pragma: no cover - cascades make this unreachable
        raise HTTPException(409, detail=str(exc)) from exc
    twin.forget_run(run_id)  # its cached overlays go with it
    return Response(status_code=204)
