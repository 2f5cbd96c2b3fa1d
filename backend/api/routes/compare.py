"""GET /api/compare?a=ID&b=ID[&baseline=ID][&step=K]: the paper's Table 3/4 for two ended runs
(or protocol step K of each), every metric at the baseline's threshold and the change from the
baseline (backend.analysis.comparison)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, Query

from backend.analysis.comparison import compare
from backend.api.deps import SessionDep
from backend.api.schemas import ComparePublic
from backend.db import crud
from backend.db.models import LIVE_STATUSES
from backend.runconfig.model import MAX_ID
from backend.storage.read_slots import heavy_read

router = APIRouter(tags=["compare"])


@router.get("/compare", response_model=ComparePublic)
def compare_runs(
    session: SessionDep,
    a: int = Query(..., ge=1, le=MAX_ID, description="a run's id"),
    b: int = Query(..., ge=1, le=MAX_ID, description="the other run's id"),
    baseline: int | None = Query(
        None, ge=1, le=MAX_ID, description="a or b; default: the run with admittance off, else a"
    ),
    step: int | None = Query(
        None, ge=0, le=10_000, description="compare this protocol step of each run (its index)"
    ),
) -> dict[str, Any]:
    runs = {}
    for key, run_id in (("a", a), ("b", b)):
        run = crud.get_run(session, run_id=run_id)
        if run is None:
            raise HTTPException(404, detail=f"{key}: run {run_id} not found")
        if run.status in LIVE_STATUSES:
            raise HTTPException(409, detail=f"{key}: run {run_id} is still {run.status}")
        runs[key] = run
    try:
        with heavy_read():  # a pass over each run's stored force (backend.storage.read_slots)
            return compare(session, runs["a"], runs["b"], baseline_id=baseline, step=step)
    except ValueError as exc:
        raise HTTPException(422, detail=str(exc)) from exc
