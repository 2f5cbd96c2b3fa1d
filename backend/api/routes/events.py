"""GET /api/events: events of every run, for alarms that must survive a page reload."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.responses import Response

from backend.api.deps import SessionDep
from backend.api.encoded_json import encoded_json
from backend.api.schemas import IsoDatetime
from backend.db import crud
from backend.db.models import EventPublic
from backend.services.read_slots import heavy_read

router = APIRouter(tags=["events"])


@router.get("/events", response_model=list[EventPublic])
def search_events(
    session: SessionDep,
    kind: Annotated[list[str], Query(description="event kinds, e.g. safety, fault, estop")] = [],  # noqa: B006
    since: Annotated[IsoDatetime | None, Query(description="ISO 8601; events at or after")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
) -> Response:
    """Newest first. FastAPI copies list defaults per request, so the empty default is safe.
    Read and encoded under the heavy-read limit, off the event loop (backend.api.encoded_json)."""
    with heavy_read():
        events = crud.search_events(session, kinds=kind, since=since, limit=limit)
        return encoded_json([EventPublic.model_validate(e) for e in events])
