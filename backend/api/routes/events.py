"""GET /api/events: events of every run, for alarms that must survive a page reload."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.responses import Response
from sqlalchemy import Engine
from sqlmodel import Session

from backend.api.deps import EngineDep
from backend.api.encoded_json import encoded_json
from backend.api.public import EventPublic
from backend.api.schemas import IsoDatetime
from backend.db import crud
from backend.storage.read_slots import run_heavy

router = APIRouter(tags=["events"])


@router.get("/events", response_model=list[EventPublic])
async def search_events(
    engine: EngineDep,
    kind: Annotated[list[str], Query(description="event kinds, e.g. safety, fault, estop")] = [],  # noqa: B006
    since: Annotated[IsoDatetime | None, Query(description="ISO 8601; events at or after")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
) -> Response:
    """Newest first."""
    # FastAPI copies list defaults per request, so the empty default is safe. Read and encoded
    # in a heavy-read turn, off the event loop (backend.api.encoded_json).
    return await run_heavy(_answer, engine, kind, since, limit)


def _answer(engine: Engine, kinds: list[str], since: datetime | None, limit: int) -> Response:
    with Session(engine) as session:
        events = crud.search_events(session, kinds=kinds, since=since, limit=limit)
        return encoded_json([EventPublic.model_validate(e) for e in events])
