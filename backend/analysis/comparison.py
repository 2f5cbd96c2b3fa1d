"""The comparison of two runs as the paper's Tables 3 and 4: each metric of a baseline run and
of the other run at ONE force threshold, the change from the baseline in per cent, columns
labelled by what differs between the two runs, the paper's own figures beside ours for its
objects, and warnings where the numbers do not mean what the table suggests.

The baseline is the run the caller marks, else the run with admittance off (if exactly one is),
else run a. The threshold is the baseline's default (half the peak of its bellow-averaged force
over its kept window); the change is 100 (other − baseline) / |baseline|, whichever run is a.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sqlmodel import Session

from backend.analysis.compare_labels import column_labels, paper_figures
from backend.analysis.metrics import metrics_or_reason, period_of
from backend.analysis.step_metrics import step_metrics_or_reason
from backend.db import crud
from backend.db.models import Run
from controller.evaluation.metrics import METRIC_NAMES, RunMetrics, percent_change

#: Event kinds that change a run's settings while it runs.
LIVE_CHANGE_KINDS = ("gains", "mode")


@dataclass(frozen=True)
class _Side:
    run: Run
    metrics: RunMetrics | None
    why: str


def _clean(x: float | None) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def pick_baseline(a: Run, b: Run, marked: int | None) -> tuple[Run, Run]:
    """(baseline, other): the marked run, else the one with admittance off, else a."""
    if marked is not None:
        if marked not in (a.id, b.id):
            raise ValueError(f"baseline: run {marked} is neither a ({a.id}) nor b ({b.id})")
        return (a, b) if marked == a.id else (b, a)
    off_a = not (a.config or {}).get("admittance", {}).get("enabled", True)
    off_b = not (b.config or {}).get("admittance", {}).get("enabled", True)
    return (b, a) if off_b and not off_a else (a, b)


def _live_changes(session: Session, run: Run) -> list[dict[str, Any]]:
    events = crud.list_events(session, run_id=int(run.id or 0))
    return [
        {"t_s": e.t_s, "kind": e.kind, "message": e.message, "data": e.data}
        for e in events
        if e.kind in LIVE_CHANGE_KINDS
    ]


def _run_info(side: _Side, changes: list[dict[str, Any]], label: str) -> dict[str, Any]:
    run, m = side.run, side.metrics
    info: dict[str, Any] = {
        "id": run.id,
        "name": run.name,
        "status": run.status,
        "object": run.object,
        "label": label,
        "admittance_enabled": (run.config or {}).get("admittance", {}).get("enabled"),
        "live_changes": changes,
        "unavailable": side.why or None,
        "window_s": None,
        "cycles": None,
    }
    if m is not None:
        period_s = period_of(run.config)
        info["window_s"] = [m.window_s[0], m.window_s[1]]
        info["cycles"] = (m.window_s[1] - m.window_s[0]) / period_s
    return info


def _warnings(base: _Side, other: _Side, changes: dict[int, list[dict[str, Any]]]) -> list[str]:
    out = []
    for side in (base, other):
        run = side.run
        if side.metrics is None:
            out.append(f"run #{run.id}: {side.why}")
        for change in changes[int(run.id or 0)]:
            when = "" if change["t_s"] is None else f" at {change['t_s']:.1f} s"
            out.append(
                f"run #{run.id} was changed while it ran ({change['kind']}{when}: "
                f"{change['message']}): its metrics mix the settings before and after"
            )
        if run.data_incomplete:
            out.append(f"run #{run.id} has gaps in its stored data (see its gap events)")
    window = _window_mismatch(base, other)
    if window:
        out.append(window)
    return out


#: Kept windows whose lengths differ by more than this fraction are said to differ.
WINDOW_TOLERANCE = 0.02


def _window_mismatch(base: _Side, other: _Side) -> str:
    """A warning when the two runs' metrics cover windows of different length (a run stopped
    early keeps less): time above threshold, cycle frequency and the means then weigh
    different parts of the cycle, so their change is partly the window's."""
    if base.metrics is None or other.metrics is None:
        return ""
    lengths = [m.window_s[1] - m.window_s[0] for m in (base.metrics, other.metrics)]
    if abs(lengths[0] - lengths[1]) <= WINDOW_TOLERANCE * max(lengths):
        return ""
    return (
        f"the metrics cover windows of different length: run #{base.run.id} "
        f"{lengths[0]:.1f} s ({base.metrics.window_s[0]:.1f}-{base.metrics.window_s[1]:.1f} s), "
        f"run #{other.run.id} {lengths[1]:.1f} s ({other.metrics.window_s[0]:.1f}-"
        f"{other.metrics.window_s[1]:.1f} s): part of each change is the window's, not the "
        "controller's; compare runs of equal length"
    )


def _rows(base: RunMetrics | None, other: RunMetrics | None, base_is_a: bool) -> dict[str, Any]:
    change = percent_change(base.mean, other.mean) if base and other else {}
    rows = {}
    for name in METRIC_NAMES:
        b = _clean(base.mean[name]) if base else None
        o = _clean(other.mean[name]) if other else None
        rows[name] = {
            "a": b if base_is_a else o,
            "b": o if base_is_a else b,
            "baseline": b,
            "other": o,
            "change_pct": _clean(change.get(name)),
        }
    return rows


def _metrics(
    session: Session, run: Run, step: int | None, threshold_n: float | None
) -> tuple[RunMetrics | None, str]:
    """The whole run's metrics, or those of its protocol step `step`."""
    conn = session.connection()
    if step is None:
        return metrics_or_reason(
            conn, run_id=int(run.id or 0), config=run.config, threshold_n=threshold_n
        )
    events = crud.list_events(session, run_id=int(run.id or 0))
    return step_metrics_or_reason(
        conn,
        run_id=int(run.id or 0),
        config=run.config,
        events=events,
        index=step,
        threshold_n=threshold_n,
    )


def compare(
    session: Session, a: Run, b: Run, *, baseline_id: int | None = None, step: int | None = None
) -> dict[str, Any]:
    """The comparison of ended runs a and b (module docstring), or of protocol step `step` of
    each (its span, backend.analysis.step_metrics); ValueError for a baseline that is
    neither. A run whose metrics cannot be computed gets None values and a warning."""
    base_run, other_run = pick_baseline(a, b, baseline_id)
    base_m, base_why = _metrics(session, base_run, step, None)
    threshold = None if base_m is None else base_m.force_threshold_n
    if base_m is None:
        other_m, other_why = None, "no shared threshold: the baseline's metrics cannot be computed"
    else:
        other_m, other_why = _metrics(session, other_run, step, threshold)
    base, other = _Side(base_run, base_m, base_why), _Side(other_run, other_m, other_why)
    changes = {int(r.id or 0): _live_changes(session, r) for r in (base_run, other_run)}
    labels = column_labels(base_run.config or {}, other_run.config or {})
    return {
        "a": a.id,
        "b": b.id,
        "step": step,
        "baseline": base_run.id,
        "other": other_run.id,
        "force_threshold_n": threshold,
        "hysteresis_n": None if base_m is None else base_m.hysteresis_n,
        "threshold_window_s": None if base_m is None else list(base_m.window_s),
        "differs": labels.differs,
        "runs": {
            "baseline": _run_info(base, changes[int(base_run.id or 0)], labels.baseline),
            "other": _run_info(other, changes[int(other_run.id or 0)], labels.other),
        },
        "metrics": _rows(base_m, other_m, base_is_a=base_run.id == a.id),
        "paper": paper_figures(base_run, other_run, labels.differs),
        "warnings": _warnings(base, other, changes),
    }
