"""What GET /api/studies/{id} and `antrum study` report: progress, speed, the scenarios and their
baselines, every candidate's figures per group, the fronts, and the recommended gain set."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlmodel import Session

from backend.db.models import utc_now
from backend.db.study_models import Study, StudyPoint
from backend.runconfig.request import given
from backend.studies import plan, store
from backend.studies.pareto import ALL_OBJECTS, candidate_figures, front, recommend
from backend.studies.spec import PARAMETERS, StudySpec
from controller.admittance import AdmittanceGains

#: The window the current speed (and so the ETA) is measured over (s).
RATE_WINDOW_S = 60.0


def _utc(moment: datetime | None) -> datetime | None:
    """SQLite hands datetimes back without their zone; they are stored in UTC."""
    if moment is None or moment.tzinfo is not None:
        return moment
    return moment.replace(tzinfo=UTC)


def progress(study: Study, points: list[StudyPoint]) -> dict[str, Any]:
    """done/total, counts by status, elapsed, speed over the last RATE_WINDOW_S and the ETA."""
    now = utc_now()
    counts: dict[str, int] = {}
    for p in points:
        counts[p.status] = counts.get(p.status, 0) + 1
    started = _utc(study.started_at)
    ended = _utc(study.ended_at)
    elapsed = ((ended or now) - started).total_seconds() if started else 0.0
    finished = [t for p in points if (t := _utc(p.finished_at)) is not None]
    recent = [t for t in finished if (now - t).total_seconds() <= RATE_WINDOW_S]
    window = min(RATE_WINDOW_S, elapsed) if started else 0.0
    rate = len(recent) / window if window > 0 and study.status == "running" else None
    remaining = study.n_points - study.n_done
    eta = remaining / rate if rate else None
    cpu = sum(p.cpu_s or 0.0 for p in points)
    sim = sum(p.sim_s or 0.0 for p in points)
    alone = sum(1 for p in points if p.batched is False)
    return {
        "done": study.n_done,
        "total": study.n_points,
        "counts": counts,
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


def scenario_table(spec: StudySpec, points: list[StudyPoint]) -> list[dict[str, Any]]:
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
    base = given(spec.base.admittance) if spec.base.admittance is not None else {}
    gains = AdmittanceGains(**base)
    values = {
        "mass_kg": gains.mass_kg,
        "damping_n_s_per_m": gains.damping_n_s_per_m,
        "stiffness_n_per_m": gains.stiffness_n_per_m,
        "force_setpoint_n": gains.force_setpoint_n,
    }
    values |= {k: float(v) for k, v in params.items() if PARAMETERS.get(k) == "admittance"}
    return values


def fronts(spec: StudySpec, points: list[StudyPoint]) -> dict[str, Any]:
    """Per group (ALL_OBJECTS and each object): candidates, the front, the recommendation."""
    objects = [s.object for s in plan.scenarios(spec)]
    out: dict[str, Any] = {}
    for group, figures in candidate_figures(points, objects).items():
        on_front = front(figures)
        best = recommend(on_front)
        out[group] = {
            "candidates": [f.to_dict() | {"gains": gains_of(spec, f.params)} for f in figures],
            "front": [f.candidate for f in on_front],
            "recommended": None if best is None else best.candidate,
        }
    return out


_CACHE: dict[tuple[Any, ...], dict[str, Any]] = {}


def cached_summary(session: Session, study: Study) -> dict[str, Any]:
    """`study_summary`, computed again only when the study's state has changed (a page polls
    a running study every second; its points change once per finished task). Progress (the
    elapsed time, the speed, the ETA) is always fresh."""
    assert study.id is not None
    key = (study.id, study.n_done, study.status, study.ended_at, study.n_points)
    cached = _CACHE.get(key)
    points = None
    if cached is None:
        points = store.points(session, study_id=study.id, configs=False)
        cached = study_summary(study, points)
        _CACHE.clear()  # one study is looked at at a time; keep only the latest
        _CACHE[key] = cached
    if study.status in ("pending", "running"):
        if points is None:
            points = store.points(session, study_id=study.id, configs=False)
        cached = cached | {"progress": progress(study, points)}
    return cached


def study_summary(study: Study, points: list[StudyPoint]) -> dict[str, Any]:
    """The whole report of a study (module docstring)."""
    spec = StudySpec.model_validate(study.spec)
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
        "progress": progress(study, points),
        "objects": list(spec.objects),
        "parameters": list(spec.space),
        "scenarios": scenario_table(spec, points),
        "groups": groups,
        "recommended": recommended,
    }
