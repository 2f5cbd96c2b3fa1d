"""Alarms as the server keeps them, the same for every browser: what is an alarm, and who
acknowledged it when (table alarm_ack).

An alarm is one incident: an event of an alarm kind (a safety trip, a fault, an emergency stop,
a refused command), keyed "event:<id>", or a run that ended aborted, failed or interrupted
without such an event (a run left live by a killed server, a run that could not start), keyed
"run:<id>". So an e-stop during a run is one alarm (its `estop` event), not also the run it
aborted. Times are the server's (the event's wall time, the run's end).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import exists, select
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session, col

from backend.db.models import AlarmAck, Event, Run, utc_now

ALARM_KINDS = ("safety", "fault", "estop", "error", "suspend", "suspend_timeout")
ABNORMAL_ENDS = ("aborted", "failed", "interrupted")
#: An alarm's message is shown in one line under the status bar: longer reasons are cut.
MESSAGE_CHARS = 400


class UnknownAlarmError(LookupError):
    """An acknowledgement named a key that is no alarm (no such event or run, or not one)."""


@dataclass(frozen=True)
class Alarm:
    key: str
    kind: str
    run_id: int | None
    t_s: float | None
    message: str
    at: datetime
    acked_by: str | None = None
    acked_at: datetime | None = None

    def public(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _event_alarms(session: Session, since: datetime, limit: int) -> list[Alarm]:
    query = (
        select(Event, AlarmAck)
        .outerjoin(AlarmAck, col(AlarmAck.event_id) == col(Event.id))
        .where(col(Event.kind).in_(ALARM_KINDS), col(Event.wall_time) >= since)
        .order_by(col(Event.id).desc())
        .limit(limit)
    )
    return [
        Alarm(
            f"event:{event.id}",
            event.kind,
            event.run_id,
            event.t_s,
            event.message[:MESSAGE_CHARS],
            event.wall_time,
            None if ack is None else ack.operator,
            None if ack is None else ack.acked_at,
        )
        for event, ack in session.execute(query)
    ]


def _has_alarm_event() -> Any:
    return exists().where(col(Event.run_id) == col(Run.id), col(Event.kind).in_(ALARM_KINDS))


def _run_alarms(session: Session, since: datetime, limit: int) -> list[Alarm]:
    query = (
        select(Run, AlarmAck)
        .outerjoin(AlarmAck, col(AlarmAck.run_id) == col(Run.id))
        .where(col(Run.status).in_(ABNORMAL_ENDS), col(Run.ended_at) >= since)
        .where(~_has_alarm_event())
        .order_by(col(Run.id).desc())
        .limit(limit)
    )
    alarms = []
    for run, ack in session.execute(query):
        text = f"run #{run.id} {run.status}" + (f": {run.reason}" if run.reason else "")
        at = run.ended_at or run.created_at
        by, when = (None, None) if ack is None else (ack.operator, ack.acked_at)
        alarms.append(
            Alarm(f"run:{run.id}", run.status, run.id, None, text[:MESSAGE_CHARS], at, by, when)
        )
    return alarms


def list_alarms(session: Session, *, since: datetime, limit: int = 200) -> list[Alarm]:
    """Alarms raised at or after `since`, newest first, acknowledged or not."""
    alarms = _event_alarms(session, since, limit) + _run_alarms(session, since, limit)
    alarms.sort(key=lambda a: a.at, reverse=True)
    return alarms[:limit]


def _target(session: Session, key: str) -> tuple[str, int]:
    """("event" | "run", id) of an alarm key, UnknownAlarmError if it names no alarm."""
    kind, _, number = key.partition(":")
    row_id = int(number)
    if kind == "event":
        event = session.get(Event, row_id)
        if event is None or event.kind not in ALARM_KINDS:
            raise UnknownAlarmError(f"{key}: no alarm event {row_id}")
    else:
        run = session.get(Run, row_id)
        if run is None or run.status not in ABNORMAL_ENDS:
            raise UnknownAlarmError(f"{key}: run {row_id} did not end abnormally")
    return kind, row_id


def acknowledge(session: Session, *, keys: Sequence[str], operator: str) -> int:
    """Store `operator` and now as the acknowledgement of every key not acknowledged yet (an
    alarm keeps its first acknowledgement); returns how many were new. UnknownAlarmError, and
    nothing stored, if a key names no alarm."""
    targets = {_target(session, key) for key in keys}
    try:
        return _store_acks(session, targets, operator)
    except IntegrityError:  # another browser acknowledged one of them meanwhile: skip it now
        session.rollback()
        return _store_acks(session, targets, operator)


def _store_acks(session: Session, targets: set[tuple[str, int]], operator: str) -> int:
    now = utc_now()
    new = 0
    for kind, row_id in sorted(targets):
        column = AlarmAck.event_id if kind == "event" else AlarmAck.run_id
        if session.scalar(select(col(AlarmAck.id)).where(col(column) == row_id)) is not None:
            continue
        ids = {"event_id": row_id} if kind == "event" else {"run_id": row_id}
        session.add(AlarmAck(**ids, operator=operator, acked_at=now))
        new += 1
    session.commit()
    return new
