"""Storing a study: its row, its planned points, and each point's outcome exactly once.

Points are inserted when planned (an index already there is left alone) and completed by an
update of a *pending* row only, so an outcome that arrives twice changes nothing the second
time; `n_done` is recounted from the rows in the same transaction. The force changes of a
candidate are computed here, against its scenario's baseline as stored.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from datetime import datetime
from typing import Any, NamedTuple

from sqlalchemy import ColumnElement, Connection, func, select, update
from sqlalchemy.orm import defer
from sqlmodel import Session, col

from backend.db.models import utc_now
from backend.db.study_models import LIVE_STUDY_STATUSES, Study, StudyPoint
from backend.studies.execute import PointOutcome
from controller.evaluation.metrics import percent_change

#: Baseline figures of a scenario: (mean force, peak force, threshold), N.
Baseline = tuple[float, float, float]


def create_study(session: Session, *, study: Study) -> Study:
    session.add(study)
    session.commit()
    session.refresh(study)
    return study


def get_study(session: Session, *, study_id: int) -> Study | None:
    return session.get(Study, study_id)


def list_studies(session: Session, *, offset: int = 0, limit: int = 100) -> tuple[list[Study], int]:
    count = session.execute(select(func.count()).select_from(Study)).scalar_one()
    query = select(Study).order_by(col(Study.id).desc()).offset(offset).limit(limit)
    return list(session.scalars(query)), int(count)


def live_studies(session: Session, *, owner: str | None = None) -> list[Study]:
    """Studies pending or running (of one owner, if given), oldest first."""
    conditions: list[ColumnElement[bool]] = [col(Study.status).in_(LIVE_STUDY_STATUSES)]
    if owner is not None:
        conditions.append(col(Study.owner) == owner)
    return list(session.scalars(select(Study).where(*conditions).order_by(col(Study.id))))


def update_study(session: Session, *, study_id: int, **values: Any) -> None:
    session.execute(update(Study).where(col(Study.id) == study_id).values(**values))
    session.commit()


def delete_study(session: Session, *, study_id: int) -> bool:
    study = session.get(Study, study_id)
    if study is None:
        return False
    session.delete(study)
    session.commit()
    return True


def insert_points(conn: Connection, *, study_id: int, rows: list[dict[str, Any]]) -> int:
    """Insert planned points (each with point_index, candidate, scenario, params, config,
    generation, and a status and reason if it is decided already: refused) that are not stored
    yet; returns how many were new. The caller commits."""
    existing = set(
        conn.scalars(
            select(col(StudyPoint.point_index)).where(col(StudyPoint.study_id) == study_id)
        )
    )
    new = [
        {"study_id": study_id, "status": "pending", "reason": "", "worker": "", **row}
        | ({"finished_at": utc_now()} if row.get("status", "pending") != "pending" else {})
        for row in rows
        if row["point_index"] not in existing
    ]
    if new:
        conn.execute(StudyPoint.__table__.insert(), new)  # type: ignore[attr-defined]
        n_done = count_done(conn, study_id=study_id)
        conn.execute(update(Study).where(col(Study.id) == study_id).values(n_done=n_done))
    return len(new)


def points(
    session: Session, *, study_id: int, status: str | None = None, configs: bool = True
) -> list[StudyPoint]:
    """The study's points in index order (of one status, if given); configs=False leaves
    each point's RunConfig unread (a few kB a point, which only the runner needs)."""
    conditions = [col(StudyPoint.study_id) == study_id]
    if status is not None:
        conditions.append(col(StudyPoint.status) == status)
    query = select(StudyPoint).where(*conditions).order_by(col(StudyPoint.point_index))
    if not configs:
        query = query.options(defer(StudyPoint.config))  # type: ignore[arg-type]
    return list(session.scalars(query))


class PointRow(NamedTuple):
    """What a study's summary reads of a point: its place, outcome and figures, without its
    RunConfig and metrics (backend.studies.pareto.PointFigures, and the scenario table's)."""

    point_index: int
    candidate: int | None
    scenario: int
    status: str
    reason: str
    params: dict[str, Any] | None
    mean_force_n: float | None
    peak_force_n: float | None
    force_threshold_n: float | None
    tracking_rms_m: float | None
    mean_force_change_pct: float | None
    peak_force_change_pct: float | None


def point_rows(conn: Connection, *, study_id: int) -> list[PointRow]:
    """The study's points as PointRows in index order: their columns only, no ORM object (a
    99,000-point study's objects took 4 s to load)."""
    columns = [getattr(StudyPoint, name) for name in PointRow._fields]
    query = select(*columns).where(col(StudyPoint.study_id) == study_id)
    rows = conn.execute(query.order_by(col(StudyPoint.point_index)))
    return [PointRow(*row) for row in rows]


@dataclass(frozen=True)
class PointCounts:
    """A study's points in figures: how many of each status, CPU and simulated seconds in
    all, how many ran alone (not batched), and how many finished since a moment."""

    counts: dict[str, int]
    cpu_s: float
    sim_s: float
    alone: int
    recent: int


def point_counts(conn: Connection, *, study_id: int, since: datetime) -> PointCounts:
    """The PointCounts of a study, counted by the database (no point is read here)."""
    finished = col(StudyPoint.finished_at)
    query = (
        select(
            col(StudyPoint.status),
            func.count(),
            func.total(col(StudyPoint.cpu_s)),
            func.total(col(StudyPoint.sim_s)),
            func.count().filter(col(StudyPoint.batched).is_(False)),
            func.count().filter(finished.is_not(None), finished >= since),
        )
        .where(col(StudyPoint.study_id) == study_id)
        .group_by(col(StudyPoint.status))
    )
    rows = conn.execute(query).all()
    return PointCounts(
        counts={str(r[0]): int(r[1]) for r in rows},
        cpu_s=float(sum(r[2] for r in rows)),
        sim_s=float(sum(r[3] for r in rows)),
        alone=int(sum(r[4] for r in rows)),
        recent=int(sum(r[5] for r in rows)),
    )


def get_point(session: Session, *, study_id: int, point_index: int) -> StudyPoint | None:
    return session.get(StudyPoint, (study_id, point_index))


def count_done(conn: Connection, *, study_id: int) -> int:
    query = (
        select(func.count())
        .select_from(StudyPoint)
        .where(col(StudyPoint.study_id) == study_id, col(StudyPoint.status) != "pending")
    )
    return int(conn.execute(query).scalar_one())


def _changes(outcome: PointOutcome, baseline: Baseline | None) -> dict[str, float | None]:
    metrics = outcome.metrics
    if metrics is None or baseline is None:
        return {"mean_force_change_pct": None, "peak_force_change_pct": None}
    change = percent_change(
        {"mean": baseline[0], "peak": baseline[1]},
        {"mean": metrics["mean_force_n"], "peak": metrics["peak_force_n"]},
    )
    return {"mean_force_change_pct": change["mean"], "peak_force_change_pct": change["peak"]}


def record_outcomes(
    conn: Connection,
    *,
    study_id: int,
    outcomes: Iterable[tuple[PointOutcome, Baseline | None]],
) -> int:
    """Complete each pending point with its outcome (and its change against the baseline
    given with it), recount the study's n_done; returns how many points were completed now.
    The caller commits."""
    completed = 0
    now = utc_now()
    for outcome, baseline in outcomes:
        metrics = outcome.metrics or {}
        values = {
            "status": outcome.status,
            "reason": outcome.reason[:2000],
            "metrics": outcome.metrics,
            "force_threshold_n": outcome.force_threshold_n,
            "mean_force_n": metrics.get("mean_force_n"),
            "peak_force_n": metrics.get("peak_force_n"),
            "tracking_rms_m": metrics.get("tracking_rms_m"),
            "spectral_radius": outcome.spectral_radius,
            "batched": outcome.batched,
            "worker": outcome.worker[:300],
            "cpu_s": outcome.cpu_s,
            "sim_s": outcome.sim_s,
            "finished_at": now,
            **_changes(outcome, baseline),
        }
        result = conn.execute(
            update(StudyPoint)
            .where(
                col(StudyPoint.study_id) == study_id,
                col(StudyPoint.point_index) == outcome.index,
                col(StudyPoint.status) == "pending",
            )
            .values(**values)
        )
        completed += int(result.rowcount)
    n_done = count_done(conn, study_id=study_id)
    conn.execute(update(Study).where(col(Study.id) == study_id).values(n_done=n_done))
    return completed
