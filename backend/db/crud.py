"""Small keyword-only functions over the tables; the one place that writes SQL for the service."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import ColumnElement, Connection, delete, func, select, update
from sqlmodel import Session, col

from backend.db.models import (
    LIVE_STATUSES,
    Calibration,
    Event,
    RigProfile,
    Run,
    SampleBlock,
    SampleEnvelope,
)
from controller.identification.rig_profile import models_from_dict
from controller.model.params import BellowParams


def create_run(session: Session, *, run: Run) -> Run:
    session.add(run)
    session.commit()
    session.refresh(run)
    return run


def get_run(session: Session, *, run_id: int) -> Run | None:
    return session.get(Run, run_id)


def _as_utc(moment: datetime) -> datetime:
    """A bound in UTC (a time without a zone is taken as UTC, like the stored ones)."""
    return moment.replace(tzinfo=UTC) if moment.tzinfo is None else moment.astimezone(UTC)


def list_runs(
    session: Session,
    *,
    status: str | None = None,
    object_name: str | None = None,
    mode: str | None = None,
    operator: str | None = None,
    created_after: datetime | None = None,
    created_before: datetime | None = None,
    offset: int = 0,
    limit: int = 100,
) -> tuple[list[Run], int]:
    """Runs newest first matching every filter given, and the total count of matches.

    created_after / created_before bound the creation time (inclusive / exclusive, UTC).
    """
    conditions = []
    if created_after is not None:
        conditions.append(col(Run.created_at) >= _as_utc(created_after))
    if created_before is not None:
        conditions.append(col(Run.created_at) < _as_utc(created_before))
    if status is not None:
        conditions.append(col(Run.status) == status)
    if object_name is not None:
        conditions.append(col(Run.object) == object_name)
    if mode is not None:
        conditions.append(col(Run.mode) == mode)
    if operator is not None:
        conditions.append(col(Run.operator) == operator)
    count = session.execute(select(func.count()).select_from(Run).where(*conditions)).scalar_one()
    query = select(Run).where(*conditions).order_by(col(Run.id).desc()).offset(offset).limit(limit)
    return list(session.scalars(query)), int(count)


def update_run(session: Session, *, run_id: int, **values: Any) -> None:
    session.execute(update(Run).where(col(Run.id) == run_id).values(**values))
    session.commit()


def delete_run(session: Session, *, run_id: int) -> bool:
    """Delete a run with its samples and events (foreign keys cascade). False if unknown."""
    result = session.execute(delete(Run).where(col(Run.id) == run_id))
    session.commit()
    return bool(result.rowcount)  # type: ignore[attr-defined]


def live_run_ids(session: Session) -> list[int]:
    """Runs still pending or running, oldest first."""
    query = select(col(Run.id)).where(col(Run.status).in_(LIVE_STATUSES)).order_by(col(Run.id))
    return [int(i) for i in session.scalars(query) if i is not None]


def add_event(
    session: Session,
    *,
    t_s: float | None = None,
    kind: str,
    message: str,
    run_id: int | None,
    data: dict[str, Any] | None = None,
    wall_time: datetime | None = None,
) -> Event:
    event = Event(t_s=t_s, kind=kind, message=message, run_id=run_id, data=data)
    if wall_time is not None:
        event.wall_time = wall_time
    session.add(event)
    session.commit()
    session.refresh(event)
    return event


def list_events(session: Session, *, run_id: int) -> list[Event]:
    query = select(Event).where(col(Event.run_id) == run_id).order_by(col(Event.id))
    return list(session.scalars(query))


#: The live changes that can switch admittance on or off, and the key of their event's data
#: that holds its state afterwards (backend/worker/process.py).
_ADMITTANCE_AFTER = {"mode": "admittance_enabled", "gains": "enabled"}


def admittance_changes(session: Session, run_ids: Sequence[int]) -> dict[int, list[bool]]:
    """Per run, admittance on (True) or off after each live change of mode or gains made while
    it ran (its `mode` and `gains` events, in order); a run without one is not in the answer.
    One query."""
    query = (
        select(col(Event.run_id), col(Event.kind), col(Event.data))
        .where(col(Event.run_id).in_(list(run_ids)), col(Event.kind).in_(_ADMITTANCE_AFTER))
        .order_by(col(Event.id))
    )
    out: dict[int, list[bool]] = {}
    for run_id, kind, data in session.execute(query):
        enabled = (data or {}).get(_ADMITTANCE_AFTER[kind])
        if isinstance(enabled, bool):
            out.setdefault(int(run_id), []).append(enabled)
    return out


def search_events(
    session: Session,
    *,
    kinds: Sequence[str] = (),
    since: datetime | None = None,
    limit: int = 100,
) -> list[Event]:
    """Events of any run, newest first: of the given kinds (all when empty), at or after since."""
    conditions: list[ColumnElement[bool]] = []
    if kinds:
        conditions.append(col(Event.kind).in_(list(kinds)))
    if since is not None:
        conditions.append(col(Event.wall_time) >= _as_utc(since))
    query = select(Event).where(*conditions).order_by(col(Event.id).desc()).limit(limit)
    return list(session.scalars(query))


def create_calibration(session: Session, *, calibration: Calibration) -> Calibration:
    session.add(calibration)
    session.commit()
    session.refresh(calibration)
    return calibration


def get_calibration(session: Session, *, calibration_id: int) -> Calibration | None:
    return session.get(Calibration, calibration_id)


def delete_calibration(session: Session, *, calibration_id: int) -> bool:
    """Delete a stored calibration. False if unknown."""
    result = session.execute(delete(Calibration).where(col(Calibration.id) == calibration_id))
    session.commit()
    return bool(result.rowcount)  # type: ignore[attr-defined]


def list_calibrations(session: Session) -> list[Calibration]:
    return list(session.scalars(select(Calibration).order_by(col(Calibration.id).desc())))


def create_profile(session: Session, *, profile: RigProfile) -> RigProfile:
    session.add(profile)
    session.commit()
    session.refresh(profile)
    return profile


def get_profile(session: Session, *, profile_id: int) -> RigProfile | None:
    return session.get(RigProfile, profile_id)


def list_profiles(session: Session) -> list[RigProfile]:
    return list(session.scalars(select(RigProfile).order_by(col(RigProfile.id).desc())))


def delete_profile(session: Session, *, profile_id: int) -> bool:
    """Delete a stored rig profile. False if unknown."""
    result = session.execute(delete(RigProfile).where(col(RigProfile.id) == profile_id))
    session.commit()
    return bool(result.rowcount)  # type: ignore[attr-defined]


def profile_models(
    session: Session, *, profile_id: int, design: BellowParams
) -> tuple[BellowParams, ...] | None:
    """The per-bellow models of a stored profile on the design's limits (None if unknown)."""
    profile = get_profile(session, profile_id=profile_id)
    if profile is None or profile.identification is None:
        return None
    return models_from_dict(profile.identification, design)


def count_rows(conn: Connection, *, table: str) -> int:
    """Rows in one of the tables (tests check that refused input wrote nothing)."""
    tables = {
        "run": Run,
        "sample_block": SampleBlock,
        "sample_envelope": SampleEnvelope,
        "event": Event,
        "calibration": Calibration,
        "rig_profile": RigProfile,
    }
    return int(conn.execute(select(func.count()).select_from(tables[table])).scalar_one())
