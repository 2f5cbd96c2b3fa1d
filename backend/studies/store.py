"""Storing a study: its row, its planned points, and each point's outcome exactly once.

Points are inserted when planned (an index already there is left alone) and completed by an
update of a *pending* row only, so an outcome that arrives twice changes nothing the second
time; `n_done` is recounted from the rows in the same transaction. The force changes of a
candidate are computed here, against its scenario's baseline as stored.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from sqlalchemy import Connection, func, select, update
from sqlalchemy.orm import defer
from sqlmodel import Session, col

from backend.db.models import utc_now
from backend.db.study_models import LIVE_STUDY_STATUSES, Study, StudyPoint
from backend.studies.execute import PointOutcome
from controller.metrics import percent_change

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
    conditions = [col(Study.status).in_(LIVE_STUDY_STATUSES)]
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
        completed += int(result.rowcount)  # type: ignore[attr-defined]
    n_done = count_done(conn, study_id=study_id)
    conn.execute(update(Study).where(col(Study.id) == study_id).values(n_done=n_done))
    return completed
