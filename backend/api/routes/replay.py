"""Replay: a stored run again on the simulated rig, and how far two runs' samples are apart."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, Query
from sqlmodel import Session

from backend.analysis.sample_difference import sample_difference
from backend.api.deps import EngineDep, LimitsDep, ManagerDep, RunId, SessionDep
from backend.api.public import RunPublic
from backend.api.schemas import ReplayCreate
from backend.db import crud
from backend.db.models import Run
from backend.runconfig.model import MAX_ID
from backend.runs.admission import check_config, pre_run_check
from backend.runs.replay import ReplayRefusedError, plan_replay, replay_meta
from backend.storage.read_slots import heavy_read

router = APIRouter(prefix="/runs", tags=["replay"])


@router.post("/{run_id}/replay", status_code=201, response_model=RunPublic)
def replay_run(
    run_id: RunId,
    session: SessionDep,
    manager: ManagerDep,
    limits: LimitsDep,
    body: ReplayCreate | None = None,
) -> Run:
    """Start a new run that replays stored run `run_id` on the simulated rig: its RunConfig and
    its live changes (gains, modes, admittance on/off) at the control steps they took effect,
    ending as the source did (a stopped or e-stopped source: stopped or aborted at its last
    step, with a `stop` or `estop` event saying which run's end it replays). The new run's
    `source_run_id` is `run_id`; compare them with GET .../difference."""
    body = body or ReplayCreate()
    try:
        plan = plan_replay(session, run_id)
    except LookupError as exc:
        raise HTTPException(404, detail=str(exc)) from exc
    except ReplayRefusedError as exc:
        raise HTTPException(exc.status_code, detail=str(exc)) from exc
    config = plan.config.model_copy(update={"realtime": body.realtime})
    try:
        check_config(config, limits)
    except ValueError as exc:
        raise HTTPException(422, detail=f"run {run_id} cannot be replayed here: {exc}") from exc
    source = crud.get_run(session, run_id=run_id)
    assert source is not None
    meta = replay_meta(source, body.model_dump())
    return manager.start_run(
        meta=meta,
        config=config,
        check=pre_run_check(config),
        source_run_id=run_id,
        timeline=plan.timeline,
        ending=plan.ending,
        stop_at_step=plan.steps,
    )


@router.get("/{run_id}/difference")
def read_difference(
    run_id: RunId,
    engine: EngineDep,
    against: int | None = Query(
        None, ge=1, le=MAX_ID, description="the other run (default: the run it replays)"
    ),
) -> dict[str, Any]:
    """Largest |difference| per signal (SI units) between this run's stored samples and
    another's, step by step; `identical` when every shared step is equal bit for bit and both
    hold the same steps."""
    with heavy_read(), Session(engine) as session:
        run = crud.get_run(session, run_id=run_id)
        if run is None:
            raise HTTPException(404, detail=f"run {run_id} not found")
        other = against if against is not None else run.source_run_id
        if other is None:  # a well-formed request this run cannot answer: a 409, not a 422
            raise HTTPException(
                409, detail=f"run {run_id} replays no run: name the other run with ?against=ID"
            )
        if crud.get_run(session, run_id=other) is None:
            raise HTTPException(404, detail=f"run {other} not found")
        return sample_difference(session.connection(), run_id=run_id, other_id=other)
