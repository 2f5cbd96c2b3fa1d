"""Alarms kept by the server (backend.runs.alarms): GET /api/alarms lists the recent ones
with who acknowledged them, POST /api/alarms/ack acknowledges some in an operator's name and
tells every open page (a stream message `{"type": "alarms"}`), so all browsers show the same."""

from __future__ import annotations

from datetime import timedelta
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Request

from backend.api.deps import SessionDep
from backend.api.schemas import AlarmAckIn, AlarmsPublic, IsoDatetime
from backend.db.models import utc_now
from backend.runs import alarms as alarm_service

router = APIRouter(prefix="/alarms", tags=["alarms"])
#: Without `since`, the alarms of the last day.
RECENT = timedelta(days=1)


def _listing(session: SessionDep, since: Any, limit: int) -> dict[str, Any]:
    found = alarm_service.list_alarms(session, since=since or utc_now() - RECENT, limit=limit)
    data = [a.public() for a in found]
    return {"data": data, "active": sum(1 for a in found if a.acked_at is None)}


@router.get("", response_model=AlarmsPublic)
def list_alarms(
    session: SessionDep,
    since: Annotated[IsoDatetime | None, Query(description="ISO 8601; default a day ago")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
) -> dict[str, Any]:
    """Newest first, acknowledged or not (acked_by / acked_at say by whom and when)."""
    return _listing(session, since, limit)


@router.post("/ack", response_model=AlarmsPublic)
def acknowledge(body: AlarmAckIn, session: SessionDep, request: Request) -> dict[str, Any]:
    """Acknowledge the alarms `keys` as `operator`; an alarm keeps its first acknowledgement."""
    try:
        alarm_service.acknowledge(session, keys=body.keys, operator=body.operator)
    except alarm_service.UnknownAlarmError as exc:
        raise HTTPException(404, detail=f"keys: {exc}") from exc
    request.app.state.hub.publish({"type": "alarms"})
    return _listing(session, None, 200)
