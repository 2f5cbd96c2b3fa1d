"""What GET /api/studies/{id} and `antrum study` report: progress, speed, the scenarios and their
baselines, every candidate's figures per group, the fronts, and the recommended gain set.

A GET of a running study (a page polls every second) reads no point for its progress (the
database counts them) and makes its report again only when points have finished and REFRESH_S
has gone by, from the points' columns alone; the report is encoded once. Each GET of a running
99,000-point study read every point as an object and summarised them again (5.6 s, a 72 MB
answer), and the progress read them all again even when nothing had changed."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

import orjson
from sqlmodel import Session

from backend.db.models import utc_now
from backend.db.study_models import Study, StudyPoint
from backend.runconfig.request import given
from backend.studies import plan, store
from backend.studies.pareto import ALL_OBJECTS, candidate_figures, front, recommend
from backend.studies.spec import PARAMETERS, StudySpec
from controller.laws.admittance import AdmittanceGains

#: The window the current speed (and so the ETA) is measured over (s).
RATE_WINDOW_S = 60.0
#: While a study runs, its report (scenarios, fronts, recommendation) is made again at most
#: this often (s): a page polls every second, and a 20,000-point report takes a few tenths.
REFRESH_S = 5.0
#: A point as the report reads it: a stored StudyPoint, or its columns (store.PointRow).
Point = StudyPoint | store.PointRow


def _utc(moment: datetime | None) -> datetime | None:
    """SQLite hands datetimes back without their zone; they are stored in UTC."""
    if moment is None or moment.tzinfo is not None:
        return moment
    return moment.replace(tzinfo=UTC)


def counts_of(points: Sequence[StudyPoint], since: datetime) -> store.PointCounts:
    """The PointCounts of points in hand (store.point_counts counts them in the database)."""
    counts: dict[str, int] = {}
    for p in points:
        counts[p.status] = counts.get(p.status, 0) + 1
    recent = [t for p in points if (t := _utc(p.finished_at)) is not None and t >= since]
    return store.PointCounts(
        counts=counts,
        cpu_s=sum(p.cpu_s or 0.0 for p in points),
        sim_s=sum(p.sim_s or 0.0 for p in points),
        alone=sum(1 for p in points if p.batched is False),
        recent=len(recent),
    )


def progress(study: Study, figures: store.PointCounts, now: datetime) -> dict[str, Any]:
    """done/total, counts by status, elapsed, speed over the last RATE_WINDOW_S (figures.recent
    counts the points finished since now - RATE_WINDOW_S) and the ETA."""
    started = _utc(study.started_at)
    ended = _utc(study.ended_at)
    elapsed = ((ended or now) - started).total_seconds() if started else 0.0
    window = min(RATE_WINDOW_S, elapsed) if started else 0.0
    rate = figures.recent / window if window > 0 and study.status == "running" else None
    remaining = study.n_points - study.n_done
    eta = remaining / rate if rate else None
    cpu, sim, alone = figures.cpu_s, figures.sim_s, figures.alone
    return {
        "done": study.n_done,
        "total": study.n_points,
        "counts": figures.counts,
        "elapsed_s": elapsed,
        "points_per_s": rate,
        "eta_s": eta,
        "cpu_s": cpu,
        "simulated_s": sim,
        "simulated_s_per_cpu_s": sim / cpu if cpu > 0 else None,
        "points_run_alone": alone,
        "note": (
            f"{alone} points have actuator effects (valves, friction, latency), which cannot "
            "be batched: they ran one by one"
            if alone
            else ""
        ),
    }


def fresh_progress(session: Session, study: Study) -> dict[str, Any]:
    """progress() from the database's counts: no point is read."""
    assert study.id is not None
    now = utc_now()
    since = now - timedelta(seconds=RATE_WINDOW_S)
    figures = store.point_counts(session.connection(), study_id=study.id, since=since)
    return progress(study, figures, now)


def scenario_table(spec: StudySpec, points: Sequence[Point]) -> list[dict[str, Any]]:
    """Every scenario with its baseline's figures (what the changes are measured against)."""
    baselines = {p.scenario: p for p in points if p.candidate is None}
    out = []
    for s in plan.scenarios(spec):
        b = baselines.get(s.index)
        out.append(
            {
                "index": s.index,
                "object": s.object,
                "mode": s.mode,
                "variation": s.variation_label,
                "seed": s.seed,
                "baseline": None
                if b is None
                else {
                    "point_index": b.point_index,
                    "status": b.status,
                    "reason": b.reason,
                    "mean_force_n": b.mean_force_n,
                    "peak_force_n": b.peak_force_n,
                    "force_threshold_n": b.force_threshold_n,
                    "tracking_rms_m": b.tracking_rms_m,
                },
            }
        )
    return out


def gains_of(spec: StudySpec, params: dict[str, Any]) -> dict[str, float]:
    """The admittance gains a candidate runs with: the base's, then its varied ones."""
    values = dict(_base_gains(spec))
    values |= {k: float(v) for k, v in params.items() if PARAMETERS.get(k) == "admittance"}
    return values


def _base_gains(spec: StudySpec) -> dict[str, float]:
    """The base's admittance gains (AdmittanceGains' defaults under the base's)."""
    base: dict[str, Any] = given(spec.base.admittance) if spec.base.admittance is not None else {}
    gains = AdmittanceGains(**base)
    return {
        "mass_kg": gains.mass_kg,
        "damping_n_s_per_m": gains.damping_n_s_per_m,
        "stiffness_n_per_m": gains.stiffness_n_per_m,
        "force_setpoint_n": gains.force_setpoint_n,
    }


def fronts(spec: StudySpec, points: Sequence[Point]) -> dict[str, Any]:
    """Per group (ALL_OBJECTS and each object): candidates, the front, the recommendation."""
    objects = [s.object for s in plan.scenarios(spec)]
    base = _base_gains(spec)  # once: a dataclass a candidate cost 1 s in 50,000
    gains: dict[int, dict[str, float]] = {}  # a candidate's, the same in every group
    out: dict[str, Any] = {}
    for group, figures in candidate_figures(points, objects).items():
        on_front = front(figures)
        best = recommend(on_front)
        for f in figures:
            if f.candidate not in gains:
                gains[f.candidate] = _with(base, f.params)
        out[group] = {
            "candidates": [f.to_dict() | {"gains": gains[f.candidate]} for f in figures],
            "front": [f.candidate for f in on_front],
            "recommended": None if best is None else best.candidate,
        }
    return out


def _with(base: dict[str, float], params: dict[str, Any]) -> dict[str, float]:
    return base | {k: float(v) for k, v in params.items() if PARAMETERS.get(k) == "admittance"}


@dataclass(frozen=True)
class _Report:
    """A study's report (its summary but progress) as of n_done points done, and its JSON."""

    key: tuple[Any, ...]
    n_done: int
    made_at: float
    body: dict[str, Any]
    encoded: bytes


_LATEST: dict[int, _Report] = {}


def _report_of(session: Session, study: Study) -> _Report:
    """The study's report, made again only when it may have changed: its status, end or size
    changed; or, while it runs, points finished and REFRESH_S went by since the last one."""
    assert study.id is not None
    key = (study.id, study.status, study.ended_at, study.n_points)
    kept = _LATEST.get(study.id)
    now = time.monotonic()
    recent = kept is not None and (kept.n_done == study.n_done or now - kept.made_at < REFRESH_S)
    if kept is not None and kept.key == key and recent:
        return kept
    points = store.point_rows(session.connection(), study_id=study.id)
    body = report(StudySpec.model_validate(study.spec), points)
    made = _Report(key, study.n_done, now, body, orjson.dumps(body)[1:-1])
    _LATEST.clear()  # one study is looked at at a time; keep only the latest
    _LATEST[study.id] = made
    return made


def cached_summary(session: Session, study: Study) -> dict[str, Any]:
    """The study's summary: its report (_report_of: while it runs, at most REFRESH_S old) and
    its progress, always fresh and counted by the database."""
    return {"progress": fresh_progress(session, study), **_report_of(session, study).body}


def summary_json(session: Session, study: Study) -> bytes:
    """cached_summary as JSON, its report encoded once per report: a GET costs the progress."""
    progress_json = orjson.dumps(fresh_progress(session, study), option=orjson.OPT_UTC_Z)
    return b'{"progress":' + progress_json + b"," + _report_of(session, study).encoded + b"}"


def report(spec: StudySpec, points: Sequence[Point]) -> dict[str, Any]:
    """Everything of a study's summary but its progress (module docstring)."""
    groups = fronts(spec, points)
    across = groups[ALL_OBJECTS]
    recommended = None
    if across["recommended"] is not None:
        figures = next(c for c in across["candidates"] if c["candidate"] == across["recommended"])
        recommended = {
            "candidate": figures["candidate"],
            "params": figures["params"],
            "gains": gains_of(spec, figures["params"]),
            "figures": {k: figures[k] for k in ("mean_force_change_pct", "peak_force_change_pct",
                                                "tracking_rms_m", "mean_force_n")},
            "rule": "the knee of the across-objects front: nearest the ideal corner with both "
            "objectives scaled to [0, 1] over the front",
        }  # fmt: skip
    return {
        "objects": list(spec.objects),
        "parameters": list(spec.space),
        "scenarios": scenario_table(spec, points),
        "groups": groups,
        "recommended": recommended,
    }


def study_summary(study: Study, points: list[StudyPoint]) -> dict[str, Any]:
    """The whole summary of a study from its points in hand (`antrum study`'s)."""
    now = utc_now()
    since = now - timedelta(seconds=RATE_WINDOW_S)
    spec = StudySpec.model_validate(study.spec)
    return {"progress": progress(study, counts_of(points, since), now), **report(spec, points)}
