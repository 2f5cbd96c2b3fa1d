"""Run metrics from the stored samples, and the comparison of two runs at one threshold."""

from __future__ import annotations

import logging
import math
from typing import Any

from sqlalchemy import Connection

from backend.db import crud
from backend.runconfig.model import RunConfig
from backend.services.block_metrics import NotSummarisableError, stored_metrics
from controller.metrics import METRIC_NAMES, RunMetrics, percent_change
from hardware.closed_loop import Recording
from hardware.experiment import score

log = logging.getLogger(__name__)


def load_recording(conn: Connection, *, run_id: int) -> Recording:
    """Every sample of a run, decoded (the whole run in memory: for short runs and tests)."""
    _steps, t_s, fields = crud.read_samples(conn, run_id=run_id)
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
    summaries and one pass over its force (backend/services/block_metrics.py); a run that the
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
    """The stored metrics of an ended run (its own default threshold), None if not computable.

    The run's samples are complete, so its open tail is sealed first, in the caller's
    transaction: the run's end and its packed samples are stored together (a database error
    rolls back both, and the writer retries the end). Packing computes before it writes, so a
    failure there is logged and leaves the open rows as they are, readable.
    """
    try:
        crud.seal_samples(conn, run_id=run_id)
    except (ValueError, ArithmeticError, MemoryError):
        log.exception("run %s: its samples stay unpacked", run_id)
    try:
        result = run_metrics(conn, run_id=run_id, config=config, threshold_n=None)
    except ValueError as exc:
        log.warning("metrics of run %s: %s", run_id, exc)
        return None
    return None if result is None else metrics_json(result)


def compare(
    conn: Connection,
    *,
    a: tuple[int, dict[str, Any] | None],
    b: tuple[int, dict[str, Any] | None],
) -> dict[str, Any]:
    """Each metric of runs a and b at ONE force threshold, and the change from a to b (%).

    The threshold is that of the run without admittance (half the peak of its bellow-averaged
    force after the first cycle); if both or neither ran without admittance, run a's.
    """
    (id_a, cfg_a), (id_b, cfg_b) = a, b
    off_a = not admittance_on(cfg_a)
    off_b = not admittance_on(cfg_b)
    baseline_id, baseline_cfg = (id_b, cfg_b) if off_b and not off_a else (id_a, cfg_a)
    base = run_metrics(conn, run_id=baseline_id, config=baseline_cfg, threshold_n=None)
    if base is None:
        raise ValueError(f"run {baseline_id} has too few samples to compare")
    threshold = base.force_threshold_n
    # At its own threshold the baseline's metrics are `base` itself: computed once.
    ma = (
        base
        if id_a == baseline_id
        else run_metrics(conn, run_id=id_a, config=cfg_a, threshold_n=threshold)
    )
    mb = (
        base
        if id_b == baseline_id
        else run_metrics(conn, run_id=id_b, config=cfg_b, threshold_n=threshold)
    )
    if ma is None or mb is None:
        raise ValueError("both runs need at least two samples to compare")
    change = percent_change(ma.mean, mb.mean)
    rows = {
        name: {
            "a": _clean(ma.mean[name]),
            "b": _clean(mb.mean[name]),
            "change_pct": _clean(change[name]),
        }
        for name in METRIC_NAMES
    }
    return {
        "a": id_a,
        "b": id_b,
        "baseline": baseline_id,
        "force_threshold_n": threshold,
        "metrics": rows,
    }
