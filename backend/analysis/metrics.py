"""Run metrics from the stored samples: a run's own at its end, or at a given threshold."""

from __future__ import annotations

import logging
import math
from typing import Any

from sqlalchemy import Connection

from backend.analysis.block_metrics import NotSummarisableError, stored_metrics
from backend.analysis.held import HeldSpan, held_spans, without_held
from backend.runconfig.model import RunConfig
from backend.storage import run_samples
from controller.evaluation.metrics import METRIC_NAMES, RunMetrics
from loop.closed_loop import Recording
from loop.experiment import score

log = logging.getLogger(__name__)


#: The key of stored metrics that could not be computed: {"unavailable": why}.
UNAVAILABLE = "unavailable"


def load_recording(conn: Connection, *, run_id: int) -> Recording:
    """Every sample of a run, decoded (the whole run in memory: for short runs and tests)."""
    _steps, t_s, fields = run_samples.read_samples(conn, run_id=run_id)
    return Recording(t_s, fields)


def recording_metrics(
    conn: Connection, *, run_id: int, config: dict[str, Any] | None, threshold_n: float | None
) -> RunMetrics | None:
    """`score` of the whole decoded recording: the definition `run_metrics` reproduces."""
    recording = load_recording(conn, run_id=run_id)
    if len(recording) < 2:
        return None
    return score(recording, period_of(config), threshold_n)


def period_of(config: dict[str, Any] | None) -> float:
    """The run's reference period (s) from its stored RunConfig."""
    if not config or "trajectory" not in config:
        raise ValueError("the run has no stored trajectory")
    return RunConfig.from_dict(config).trajectory.period_s


def admittance_on(config: dict[str, Any] | None) -> bool:
    """Whether a stored run started with admittance on (a run without a config: on)."""
    return True if not config else RunConfig.from_dict(config).admittance.enabled


def _clean(x: float | None) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def metrics_json(metrics: RunMetrics) -> dict[str, Any]:
    """The stored form: every METRIC_NAMES value (bellow average) at the top level, as
    `antrum simulate --json` prints them, then per_bellow, threshold and window."""
    out: dict[str, Any] = {name: _clean(metrics.mean[name]) for name in METRIC_NAMES}
    out["per_bellow"] = {
        name: [_clean(float(v)) for v in metrics.per_bellow[name]] for name in METRIC_NAMES
    }
    out["force_threshold_n"] = float(metrics.force_threshold_n)
    out["hysteresis_n"] = float(metrics.hysteresis_n)
    out["window_s"] = [float(metrics.window_s[0]), float(metrics.window_s[1])]
    return out


def run_metrics(
    conn: Connection, *, run_id: int, config: dict[str, Any] | None, threshold_n: float | None
) -> RunMetrics | None:
    """Metrics of a stored run (None when it has fewer than two steps), from its block
    summaries and one pass over its force (backend/analysis/block_metrics.py); a run that the
    summaries cannot serve (non-finite samples, time that does not increase) goes through
    `score` of the recording, which raises the precise ValueError."""
    period_s = period_of(config)
    try:
        return stored_metrics(conn, run_id=run_id, period_s=period_s, threshold_n=threshold_n)
    except NotSummarisableError:
        return recording_metrics(conn, run_id=run_id, config=config, threshold_n=threshold_n)


def final_metrics(
    conn: Connection, *, run_id: int, config: dict[str, Any] | None
) -> dict[str, Any] | None:
    """The stored metrics of an ended run (its own default threshold), or {"unavailable":
    why} when they cannot be computed (a run shorter than two cycles, too few samples, ...).

    The run's samples are complete, so its open tail is sealed first, in the caller's
    transaction: the run's end and its packed samples are stored together (a database error
    rolls back both, and the writer retries the end). Packing computes before it writes, so a
    failure there is logged and leaves the open rows as they are, readable.
    """
    try:
        run_samples.seal_samples(conn, run_id=run_id)
    except (ValueError, ArithmeticError, MemoryError):
        log.exception("run %s: its samples stay unpacked", run_id)
    spans = held_spans(conn, run_id=run_id)
    if spans:
        return held_run_metrics(conn, run_id=run_id, config=config, spans=spans)
    result, why = metrics_or_reason(conn, run_id=run_id, config=config, threshold_n=None)
    if result is None:
        log.info("metrics of run %s: %s", run_id, why)
        return {UNAVAILABLE: why}
    return metrics_json(result)


def held_run_metrics(
    conn: Connection, *, run_id: int, config: dict[str, Any] | None, spans: list[HeldSpan]
) -> dict[str, Any]:
    """The metrics of a run that was suspended: over its samples without the held spans
    (backend.analysis.held), with how long it was held and the spans taken out."""
    held = {
        "held_s": sum(s.held_s for s in spans),
        "held_spans_steps": [[s.first, s.end] for s in spans],
    }
    steps, t_s, fields = run_samples.read_samples(conn, run_id=run_id)
    if t_s.size < 2:
        return {UNAVAILABLE: "the run stored fewer than two samples", **held}
    run_config = RunConfig.from_dict(config or {})
    recording = without_held(Recording(t_s, fields), steps, spans, 1.0 / run_config.rate_hz)
    try:
        return {**metrics_json(score(recording, run_config.trajectory.period_s, None)), **held}
    except ValueError as exc:
        return {UNAVAILABLE: str(exc), **held}


def metrics_or_reason(
    conn: Connection, *, run_id: int, config: dict[str, Any] | None, threshold_n: float | None
) -> tuple[RunMetrics | None, str]:
    """run_metrics, or (None, why they cannot be computed)."""
    try:
        result = run_metrics(conn, run_id=run_id, config=config, threshold_n=threshold_n)
    except ValueError as exc:
        return None, str(exc)
    if result is None:
        return None, "metrics cannot be computed: the run stored fewer than two samples"
    return result, ""
