"""A protocol run's metrics step by step: every metric of the run table over each step's span.

A step's span runs from the control step its `step` event took effect at to the next one's (the
last to the run's last stored step). Each is scored as a whole run is (loop.experiment.score:
the step's first reference period discarded, at least one full period kept) at the run's own
force threshold, so the steps of a run, and the same step of two runs, are comparable. A span
too short to score says why instead. A run without a protocol is one span, its mode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sqlalchemy import Connection

from backend.analysis.held import held_spans, without_held
from backend.analysis.metrics import metrics_json
from backend.db.models import Event
from backend.runconfig.model import RunConfig
from backend.storage import run_samples
from backend.storage.reads import count_steps
from controller.evaluation.metrics import RunMetrics
from controller.motion.protocol import step_seed
from loop.closed_loop import Recording
from loop.experiment import score


@dataclass(frozen=True)
class StepWindow:
    """Protocol step `index` (`name`, `kind`) over control steps [first, end)."""

    index: int
    name: str
    kind: str
    first: int
    end: int


def step_spans(config: RunConfig, events: list[Event], n_steps: int) -> list[StepWindow]:
    """The spans of a run's steps from its `step` events (one span for a run without)."""
    if config.protocol is None:
        return [StepWindow(0, config.mode, config.mode, 0, n_steps)]
    starts = [
        (int(e.data["step"]), int(e.data["index"]))
        for e in events
        if e.kind == "step" and e.data and isinstance(e.data.get("step"), int)
    ]
    spans = []
    for i, (first, index) in enumerate(starts):
        end = starts[i + 1][0] if i + 1 < len(starts) else n_steps
        step = config.protocol.steps[index]
        spans.append(StepWindow(index, step.name, step.kind, first, min(end, n_steps)))
    return spans


def step_metrics_or_reason(
    conn: Connection,
    *,
    run_id: int,
    config: dict[str, Any] | None,
    events: list[Event],
    index: int,
    threshold_n: float | None,
) -> tuple[RunMetrics | None, str]:
    """The metrics of protocol step `index` of a run (as metrics_by_step scores it), or
    (None, why they cannot be computed)."""
    if not config:
        return None, "the run has no stored configuration"
    run_config = RunConfig.from_dict(config)
    spans = step_spans(run_config, events, count_steps(conn, run_id=run_id))
    span = next((s for s in spans if s.index == index), None)
    if span is None:
        return None, f"step: run {run_id} ran no step {index} ({len(spans)} steps ran)"
    try:
        dt = 1.0 / run_config.rate_hz
        return _score_span(conn, run_id, span, dt, run_config, threshold_n), ""
    except ValueError as exc:
        return None, str(exc)


def _period_s(config: RunConfig, index: int) -> float:
    if config.protocol is None:
        return config.trajectory.period_s
    return config.protocol.steps[index].wave(step_seed(config.simulation.seed, index)).period_s


def metrics_by_step(
    conn: Connection,
    *,
    run_id: int,
    config: dict[str, Any],
    events: list[Event],
    threshold_n: float | None,
) -> list[dict[str, Any]]:
    """One row per step: index, name, kind, start_s, end_s, and its metrics (as the run's, see
    backend.analysis.metrics.metrics_json) or {"unavailable": why}."""
    run_config = RunConfig.from_dict(config)
    dt = 1.0 / run_config.rate_hz
    rows = []
    for span in step_spans(run_config, events, count_steps(conn, run_id=run_id)):
        row: dict[str, Any] = {
            "index": span.index,
            "name": span.name,
            "kind": span.kind,
            "start_s": span.first * dt,
            "end_s": span.end * dt,
        }
        try:
            row["metrics"] = metrics_json(
                _score_span(conn, run_id, span, dt, run_config, threshold_n)
            )
        except ValueError as exc:
            row["metrics"] = {"unavailable": str(exc)}
        rows.append(row)
    return rows


def _score_span(
    conn: Connection,
    run_id: int,
    span: StepWindow,
    dt: float,
    config: RunConfig,
    threshold_n: float | None,
) -> RunMetrics:
    if span.end - span.first < 2:
        raise ValueError(f"the step ran {span.end - span.first} control steps: too few to score")
    # t = step · dt exactly as the worker stored it, so the window holds exactly the span.
    steps, t_s, fields = run_samples.read_samples(
        conn, run_id=run_id, t0=span.first * dt, t1=(span.end - 1) * dt
    )
    recording = without_held(Recording(t_s, fields), steps, held_spans(conn, run_id=run_id), dt)
    return score(recording, _period_s(config, span.index), threshold_n)
