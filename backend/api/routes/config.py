"""GET /api/config/defaults (every default and limit a run request has, and a study's rate and
duration per point) and GET /api/objects
(what can be in the lumen: the presets and the stored calibrations)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from backend.api.deps import LimitsDep, SessionDep
from backend.api.page_defaults import defaults_document, objects_list

router = APIRouter(tags=["config"])


@router.get("/config/defaults")
def read_defaults(limits: LimitsDep) -> dict[str, Any]:
    """Each mode's RunConfig as this service resolves a bare request for it, the bounds of the
    fields a run request sets, the number of bellows and the service's own defaults (SI); and
    `study_base`: the default and bounds of a gain study's duration_s and rate_hz per point."""
    return defaults_document(limits)


@router.get("/objects")
def read_objects(session: SessionDep) -> dict[str, Any]:
    """The objects a run may name (its `object`): the simulated rig's presets, then every
    stored calibration as `calibration:<id>` with its fit's R² and contact points (m)."""
    data = objects_list(session)
    return {"data": data, "count": len(data)}
