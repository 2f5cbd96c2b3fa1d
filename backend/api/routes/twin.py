"""GET /api/runs/{id}/twin: a stored run simulated again on a rig profile, over its measurement."""

from __future__ import annotations

from typing import Any

import anyio.to_thread
from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import Response

from backend.api.deps import RunId, TwinDep
from backend.api.encoded_json import encoded_json
from backend.runconfig.model import MAX_ID
from backend.storage.read_slots import run_heavy
from backend.twin.service import TwinError

router = APIRouter(prefix="/runs", tags=["twin"])


@router.get("/{run_id}/twin", response_model=dict[str, Any])
async def read_twin(
    run_id: RunId,
    twin: TwinDep,
    profile: int | None = Query(
        None, ge=1, le=MAX_ID, description="the rig profile the twin plays (default: see plays)"
    ),
) -> Response:
    """The run re-simulated with its configuration, object and live changes on the profile's
    bellows with ideal sensors: measured and simulated displacement, force and pressure per
    bellow (every `stride`-th step), their NRMSE per bellow, and what the twin `plays`."""
    try:  # in a request thread: it waits for the twin's process (its inputs take a heavy read)
        body = await anyio.to_thread.run_sync(twin.overlay, run_id, profile)
    except TwinError as exc:
        raise HTTPException(exc.status_code, detail=str(exc)) from exc
    return await run_heavy(encoded_json, body)  # ~6·10^4 numbers, off the event loop
