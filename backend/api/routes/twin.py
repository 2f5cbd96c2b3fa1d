"""GET /api/runs/{id}/twin: a stored run simulated again on a rig profile, over its measurement."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import Response

from backend.api.deps import RunId, TwinDep
from backend.api.encoded_json import encoded_json
from backend.api.schemas import MAX_ID
from backend.services.read_slots import heavy_read
from backend.services.twin import TwinError

router = APIRouter(prefix="/runs", tags=["twin"])


@router.get("/{run_id}/twin", response_model=dict[str, Any])
def read_twin(
    run_id: RunId,
    twin: TwinDep,
    profile: int | None = Query(
        None, ge=1, le=MAX_ID, description="the rig profile the twin plays (default: see plays)"
    ),
) -> Response:
    """The run re-simulated with its configuration, object and live changes on the profile's
    bellows with ideal sensors: measured and simulated displacement, force and pressure per
    bellow (every `stride`-th step), their NRMSE per bellow, and what the twin `plays`."""
    try:
        body = twin.overlay(run_id, profile)
    except TwinError as exc:
        raise HTTPException(exc.status_code, detail=str(exc)) from exc
    with heavy_read():  # ~6·10^4 numbers: encoded here, off the event loop, one at a time
        return encoded_json(body)
