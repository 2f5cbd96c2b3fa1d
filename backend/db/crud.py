"""Small keyword-only functions over the tables; the one place that writes SQL for the service."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from datetime import UTC, datetime
from itertools import chain
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Connection, Engine, delete, func, insert, select, update
from sqlmodel import Session, col

from backend.db.models import (
    LIVE_STATUSES,
    Calibration,
    Event,
    RigProfile,
    Run,
    Sample,
    utc_now,
)
from controller.params import BellowParams
from controller.rig_profile import models_from_dict
from hardware.closed_loop import SAMPLE_FIELDS

N_BELLOWS = 5
#: Columns of a packed batch: t_s, then each SAMPLE_FIELDS name for bellows 0..4 (field-major).
BATCH_COLUMNS = 1 + len(SAMPLE_FIELDS) * N_BELLOWS
_SAMPLE = Sample.__table__  # type: ignore[attr-defined]
_ROW_KEYS = ("run_id", "step", "bellow", "t_s", *SAMPLE_FIELDS)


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


def interrupt_live_runs(session: Session, *, reason: str) -> list[int]:
    """Mark every run left pending/running as interrupted (a server start-up after a crash)."""
    query = select(col(Run.id)).where(col(Run.status).in_(LIVE_STATUSES))
    ids = [int(i) for i in session.scalars(query) if i is not None]
    for run_id in ids:
        n = count_samples(session.connection(), run_id=run_id)
        update_run(
            session,
            run_id=run_id,
            status="interrupted",
            reason=reason,
            ended_at=utc_now(),
            n_samples=n // N_BELLOWS,
        )
    return ids


def add_event(
    session: Session,
    *,
    run_id: int | None,
    kind: str,
    message: str,
    t_s: float | None = None,
    data: dict[str, Any] | None = None,
    wall_time: datetime | None = None,
) -> Event:
    event = Event(run_id=run_id, kind=kind, message=message, t_s=t_s, data=data)
    if wall_time is not None:
        event.wall_time = wall_time
    session.add(event)
    session.commit()
    session.refresh(event)
    return event


def list_events(session: Session, *, run_id: int) -> list[Event]:
    query = select(Event).where(col(Event.run_id) == run_id).order_by(col(Event.id))
    return list(session.scalars(query))


def search_events(
    session: Session,
    *,
    kinds: Sequence[str] = (),
    since: datetime | None = None,
    limit: int = 100,
) -> list[Event]:
    """Events of any run, newest first: of the given kinds (all when empty), at or after since."""
    conditions = []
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
    """Rows in one of the four tables (tests check that refused input wrote nothing)."""
    tables = {
        "run": Run,
        "sample": Sample,
        "event": Event,
        "calibration": Calibration,
        "rig_profile": RigProfile,
    }
    return int(conn.execute(select(func.count()).select_from(tables[table])).scalar_one())


def count_samples(conn: Connection, *, run_id: int) -> int:
    """Stored bellow-samples of a run (rows, i.e. 5 per control step)."""
    query = select(func.count()).select_from(_SAMPLE).where(_SAMPLE.c.run_id == run_id)
    return int(conn.execute(query).scalar_one())


def insert_samples(
    conn: Connection, *, run_id: int, start_step: int, batch: NDArray[np.float64]
) -> int:
    """Insert a packed batch (k, BATCH_COLUMNS) of steps start_step.. as 5 rows each, in one
    executemany; returns the rows inserted (the caller commits).

    The statement is SQLAlchemy Core's `insert(sample)` compiled once for this dialect, and the
    rows go to the driver as tuples: building one dict per row for `conn.execute(insert, dicts)`
    costs 3-4x more CPU than the insert itself (see bench/bench_service.py).
    """
    k = batch.shape[0]
    if k == 0:
        return 0
    n_fields = len(SAMPLE_FIELDS)
    table = np.empty((k * N_BELLOWS, 3 + n_fields))
    table[:, 0] = np.repeat(np.arange(start_step, start_step + k), N_BELLOWS)
    table[:, 1] = np.tile(np.arange(N_BELLOWS), k)
    table[:, 2] = np.repeat(batch[:, 0], N_BELLOWS)
    table[:, 3:] = (
        batch[:, 1:].reshape(k, n_fields, N_BELLOWS).transpose(0, 2, 1).reshape(-1, n_fields)
    )
    rows = [(run_id, int(r[0]), int(r[1]), *r[2:]) for r in table.tolist()]
    conn.exec_driver_sql(_insert_sql(conn), rows)
    return len(rows)


_INSERT_SQL: dict[str, str] = {}


def _insert_sql(conn: Connection) -> str:
    dialect = conn.dialect
    if dialect.name not in _INSERT_SQL:
        compiled = insert(_SAMPLE).compile(dialect=dialect, column_keys=list(_ROW_KEYS))
        _INSERT_SQL[dialect.name] = str(compiled)
    return _INSERT_SQL[dialect.name]


def _sample_query(run_id: int, t0: float | None, t1: float | None, every: int) -> Any:
    fields = [_SAMPLE.c[name] for name in SAMPLE_FIELDS]
    query = select(_SAMPLE.c.step, _SAMPLE.c.t_s, *fields).where(_SAMPLE.c.run_id == run_id)
    if t0 is not None:
        query = query.where(_SAMPLE.c.t_s >= t0)
    if t1 is not None:
        query = query.where(_SAMPLE.c.t_s <= t1)
    if every > 1:
        query = query.where(_SAMPLE.c.step % every == 0)
    return query.order_by(_SAMPLE.c.step, _SAMPLE.c.bellow)


def _to_steps(rows: Sequence[Any]) -> NDArray[np.float64]:
    """Rows (step, t_s, fields...) of whole steps -> (n, 5, 2 + fields) array."""
    width = 2 + len(SAMPLE_FIELDS)
    # fromiter over the flattened rows: np.asarray on a list of Row objects is 30x slower.
    flat = np.fromiter(chain.from_iterable(rows), np.float64, count=len(rows) * width)
    return flat.reshape(-1, N_BELLOWS, width)


def read_samples(
    conn: Connection,
    *,
    run_id: int,
    t0: float | None = None,
    t1: float | None = None,
    every: int = 1,
) -> tuple[NDArray[np.int64], NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """(steps (n,), t_s (n,), {field: (n, 5)}) of the run's samples with t0 <= t_s <= t1 and
    step % every == 0, in step order."""
    arr = _to_steps(conn.execute(_sample_query(run_id, t0, t1, every)).all())
    steps = arr[:, 0, 0].astype(np.int64)
    fields = {name: arr[:, :, 2 + i].copy() for i, name in enumerate(SAMPLE_FIELDS)}
    return steps, arr[:, 0, 1].copy(), fields


def iter_sample_chunks(
    engine: Engine, *, run_id: int, chunk_steps: int = 2000
) -> Iterator[NDArray[np.float64]]:
    """The run's samples in step order as (k, 2 + 35) arrays: step, t_s, then `<field>_<bellow>`
    field-major, reading chunk_steps steps per query so memory stays bounded."""
    start = -1
    while True:
        with engine.connect() as conn:
            query = _sample_query(run_id, None, None, 1).where(_SAMPLE.c.step > start)
            rows = conn.execute(query.limit(chunk_steps * N_BELLOWS)).all()
        if not rows:
            return
        arr = _to_steps(rows)
        k = arr.shape[0]
        out = np.empty((k, 2 + len(SAMPLE_FIELDS) * N_BELLOWS))
        out[:, 0] = arr[:, 0, 0]
        out[:, 1] = arr[:, 0, 1]
        out[:, 2:] = arr[:, :, 2:].transpose(0, 2, 1).reshape(k, -1)
        yield out
        start = int(arr[-1, 0, 0])
