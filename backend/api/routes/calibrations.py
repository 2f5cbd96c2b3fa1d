"""Calibrations: POST a fit (JSON from a run's samples, or multipart with a CSV), list, read,
delete them."""

from __future__ import annotations

from typing import Any

import numpy as np
from fastapi import APIRouter, HTTPException, Request, Response
from fastapi.concurrency import run_in_threadpool
from pydantic import ValidationError
from sqlalchemy import Engine
from sqlmodel import Session

from backend.api import uploads
from backend.api.deps import CalibrationId, EngineDep, SessionDep
from backend.api.encoded_json import encoded_json
from backend.api.schemas import CalibrationFromRun
from backend.db import crud
from backend.db.models import LIVE_STATUSES, Calibration, CalibrationPublic
from backend.services import calibration as cal
from backend.services.read_slots import run_heavy
from controller.contact_fit import fit_three_phase

router = APIRouter(prefix="/calibrations", tags=["calibrations"])
FIT_ERRORS = (ValueError, ArithmeticError, np.linalg.LinAlgError)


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
async def create_calibration(request: Request, engine: EngineDep) -> Calibration:
    """JSON {"name", "run_id", "contact_m"?} or multipart form {name, file (CSV), contact_m?}.

    The body is read up to the upload limit (413 past it) without parsing on the event loop;
    the multipart form, the CSV and the fit are parsed in a worker thread."""
    limit = request.app.state.settings.upload_max_bytes
    body = await uploads.read_capped(request, limit)
    content_type = request.headers.get("content-type", "")
    if content_type.startswith("multipart/form-data"):
        form = await run_in_threadpool(uploads.parse_multipart, content_type, body)
        name, text, contact = uploads.calibration_form(form)
        return await run_in_threadpool(_from_csv, engine, name, text, contact)
    try:
        parsed = await run_in_threadpool(CalibrationFromRun.model_validate_json, body)
    except ValidationError as exc:
        raise HTTPException(422, detail=exc.errors(include_url=False)) from exc
    return await run_in_threadpool(_from_run, engine, parsed)


def _store(engine: Engine, name: str, source: str, fields: dict[str, Any]) -> Calibration:
    with Session(engine) as session:
        row = Calibration(name=name, source=source, **fields)
        stored = crud.create_calibration(session, calibration=row)
        session.expunge(stored)
        return stored


def _from_csv(engine: Engine, name: str, text: str, contact: Any) -> Calibration:
    try:
        delta, force = cal.parse_csv(text)
        contact_m = _contact_list(contact) or cal.default_contact_m()
        fit = fit_three_phase(delta, force)
    except cal.CsvFormatError as exc:
        raise HTTPException(422, detail=f"file: {exc}"[:500]) from exc
    except FIT_ERRORS as exc:
        raise HTTPException(422, detail=_fit_failed(exc)) from exc
    curve = cal.curve_points(fit, delta, force, loading_only=False)
    fields = cal.stored_fields(fit, contact_m, curve)
    return _store(engine, name, "csv", fields)


def _from_run(engine: Engine, body: CalibrationFromRun) -> Calibration:
    with Session(engine) as session:
        run = crud.get_run(session, run_id=body.run_id)
        if run is None:
            raise HTTPException(404, detail=f"run_id: run {body.run_id} not found")
        if run.status in LIVE_STATUSES:
            raise HTTPException(409, detail=f"run_id: run {body.run_id} is still {run.status}")
        _steps, _t, fields = crud.read_samples(session.connection(), run_id=body.run_id)
    disp, force = fields["disp_m"], fields["force_n"]
    try:
        given = _contact_list(body.contact_m)
        contact = np.array(given) if given else cal.estimate_contact_m(disp, force)
        fit = cal.fit_run(disp, force, contact)
    except FIT_ERRORS as exc:
        raise HTTPException(422, detail=_fit_failed(exc)) from exc
    curve = cal.curve_points(fit, disp - contact[None, :], force, loading_only=True)
    stored = cal.stored_fields(fit, contact.tolist(), curve)
    return _store(engine, body.name, f"run:{body.run_id}", stored)


def _fit_failed(exc: Exception) -> str:
    """A fit the data cannot make, in words (a sentence about the data, no exception name)."""
    return f"the three-phase fit failed on these data: {exc}"[:500]


def _contact_list(value: Any) -> list[float] | None:
    """contact_m as 5 floats (m): None/"" -> None; one number -> five; a list or "a,b,..." -> it."""
    if value is None or value == "":
        return None
    if isinstance(value, str):
        try:
            value = [float(v) for v in value.split(",")]
        except ValueError:
            raise ValueError(
                f"contact_m: {value[:60]!r} is not a number or list of numbers"
            ) from None
    values = [float(value)] * 5 if isinstance(value, int | float) else [float(v) for v in value]
    if len(values) == 1:
        values *= 5
    if len(values) != 5 or not all(np.isfinite(values)) or min(values) < 0 or max(values) > 0.1:
        raise ValueError(f"contact_m: need 1 or 5 values in [0, 0.1] (m), got {values[:5]!r}")
    return values
