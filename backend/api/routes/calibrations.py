"""Calibrations: POST a fit (JSON from a run's samples, or multipart with a CSV), list, read,
delete them."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, Request, Response
from fastapi.concurrency import run_in_threadpool
from pydantic import ValidationError
from sqlalchemy import Engine
from sqlmodel import Session

from backend.api import uploads
from backend.api.deps import CalibrationId, EngineDep, SessionDep, TwinDep
from backend.api.encoded_json import encoded_json
from backend.api.pool_jobs import run_job
from backend.api.public import CalibrationPublic
from backend.api.schemas import CalibrationFromRun
from backend.db import crud
from backend.db.models import LIVE_STATUSES, Calibration
from backend.storage import run_samples
from backend.storage.read_slots import run_heavy
from backend.twin import calibration as cal
from backend.twin import calibration_jobs as jobs

router = APIRouter(prefix="/calibrations", tags=["calibrations"])


@router.get("", response_model=list[CalibrationPublic])
async def list_calibrations(engine: EngineDep) -> Response:
    """Every calibration with its fitted curves and data."""
    # about 35 kB each: read and encoded in a heavy-read turn, off the event loop
    return await run_heavy(_calibrations_answer, engine)


def _calibrations_answer(engine: Engine) -> Response:
    with Session(engine) as session:
        found = crud.list_calibrations(session)
        return encoded_json([CalibrationPublic.model_validate(c) for c in found])


@router.get("/{calibration_id}", response_model=CalibrationPublic)
def read_calibration(calibration_id: CalibrationId, session: SessionDep) -> Calibration:
    found = crud.get_calibration(session, calibration_id=calibration_id)
    if found is None:
        raise HTTPException(404, detail=f"calibration {calibration_id} not found")
    return found


@router.delete("/{calibration_id}", status_code=204, responses={404: {"description": "unknown"}})
def delete_calibration(calibration_id: CalibrationId, session: SessionDep) -> Response:
    """Runs that used it keep their own copy of its parameters (in their configuration)."""
    if not crud.delete_calibration(session, calibration_id=calibration_id):
        raise HTTPException(404, detail=f"calibration {calibration_id} not found")
    return Response(status_code=204)


UPLOAD_FORM = {
    "type": "object",
    "properties": {
        "name": {"type": "string", "minLength": 1, "maxLength": 200},
        "file": {
            "type": "string",
            "format": "binary",
            "description": "CSV delta_mm|delta_m,force_n",
        },
        "contact_m": {
            "type": "string",
            "description": "x_c (m): one number or five, comma-separated",
        },
    },
    "required": ["name", "file"],
}
BODY_DOC = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": {"$ref": "#/components/schemas/CalibrationFromRun"}},
            "multipart/form-data": {"schema": UPLOAD_FORM},
        },
    }
}


@router.post(
    "",
    status_code=201,
    response_model=CalibrationPublic,
    openapi_extra=BODY_DOC,
)
async def create_calibration(request: Request, engine: EngineDep, twin: TwinDep) -> Calibration:
    """JSON {"name", "run_id", "contact_m"?} or multipart form {name, file (CSV), contact_m?}.

    The body is read up to the upload limit (413 past it); the form, the CSV and the fit are
    jobs of the twin's process (backend.twin.calibration_jobs), never the server's."""
    limit = request.app.state.settings.upload_max_bytes
    body = await uploads.read_capped(request, limit)
    content_type = request.headers.get("content-type", "")
    if content_type.startswith("multipart/form-data"):
        outcome = await run_job(twin.pool, "calibration", jobs.fit_upload, content_type, body)
        return await run_in_threadpool(_store, engine, _fitted(outcome), "csv")
    try:
        parsed = await run_in_threadpool(CalibrationFromRun.model_validate_json, body)
    except ValidationError as exc:  # its locs start at "body", as every route's do
        items = [{**e, "loc": ["body", *e["loc"]]} for e in exc.errors(include_url=False)]
        raise HTTPException(422, detail=items) from exc
    try:
        given = cal.contact_list(parsed.contact_m)
    except ValueError as exc:  # two to four values: contact_list's message names contact_m
        raise HTTPException(422, detail=str(exc)) from exc
    disp, force = await run_heavy(_run_samples, engine, parsed.run_id)
    outcome = await run_job(
        twin.pool, "calibration", jobs.fit_samples, parsed.name, disp, force, given
    )
    return await run_in_threadpool(_store, engine, _fitted(outcome), f"run:{parsed.run_id}")


def _fitted(outcome: jobs.Fitted | jobs.Refusal) -> jobs.Fitted:
    if isinstance(outcome, jobs.Refusal):
        raise HTTPException(422, detail=outcome.detail)
    return outcome


def _store(engine: Engine, fitted: jobs.Fitted, source: str) -> Calibration:
    with Session(engine) as session:
        row = Calibration(name=fitted.name, source=source, **fitted.fields)
        stored = crud.create_calibration(session, calibration=row)
        session.expunge(stored)
        return stored


def _run_samples(engine: Engine, run_id: int) -> tuple[Any, Any]:
    """The displacement and force of an ended run (404, 409 for a live one)."""
    with Session(engine) as session:
        run = crud.get_run(session, run_id=run_id)
        if run is None:
            raise HTTPException(404, detail=f"run_id: run {run_id} not found")
        if run.status in LIVE_STATUSES:
            raise HTTPException(409, detail=f"run_id: run {run_id} is still {run.status}")
        _steps, _t, fields = run_samples.read_samples(session.connection(), run_id=run_id)
    return fields["disp_m"], fields["force_n"]
