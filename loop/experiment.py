"""Experiments on a rig: one run, or the paper's comparison of admittance off against on.

Both runs of a comparison are scored against ONE force threshold (half the peak of the
bellow-averaged force of the run without admittance, after its first cycle), because time above
threshold and force cycle frequency are only comparable at the same threshold.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from controller.evaluation.metrics import (
    METRIC_NAMES,
    MetricsWindowError,
    RunMetrics,
    compute_metrics,
    default_force_threshold,
    kept_window_start,
    percent_change,
    window_cut_s,
)
from hardware.rig import Rig
from loop.closed_loop import LoopSettings, Recording, run_closed_loop

Progress = Callable[[str, int, int], None]


@dataclass
class RunResult:
    """A finished run: its samples, metrics (None, with why, when the run is too short to be
    scored: less than one full cycle after the discarded first), how fast the loop ran."""

    label: str
    settings: LoopSettings
    recording: Recording
    metrics: RunMetrics | None
    wall_s: float
    achieved_rate_hz: float
    dropped_frames: int
    why: str = ""


def score(recording: Recording, period_s: float, threshold_n: float | None) -> RunMetrics:
    """Metrics of a recording over one window: the first reference period discarded, at least
    one full period kept (MetricsWindowError otherwise, see kept_window_start); the default
    threshold (threshold_n None) is half the peak bellow-averaged force of that same window."""
    t = recording.t_s
    start_s = kept_window_start(float(t[0]), float(t[-1]), len(t), period_s)
    force = recording["force_n"]
    if threshold_n is None:
        threshold_n = default_force_threshold(force[t >= window_cut_s(start_s)])
    return compute_metrics(
        t,
        force,
        recording["ref_m"],
        recording["admit_ref_m"],
        recording["disp_m"],
        force_threshold_n=threshold_n,
        discard_s=period_s,  # t[0] + period_s is start_s, the same expression
    )


def _dropped(rig: Rig) -> int:
    stats = getattr(rig, "stats", None)
    return int(getattr(stats, "frames_dropped", 0)) if stats is not None else 0


def run_once(
    rig: Rig, settings: LoopSettings, label: str, progress: Progress | None = None
) -> tuple[Recording, float, float, int]:
    """Run on the rig; returns (recording, wall time (s), achieved rate (Hz), dropped frames).

    The achieved rate is steps per second of the loop itself (the controller's construction and
    pre-run check before the first step are not part of it)."""
    dropped_before = _dropped(rig)
    hook = None if progress is None else (lambda k, n: progress(label, k, n))
    start = time.perf_counter()
    recording = run_closed_loop(rig, settings, hook)
    wall = time.perf_counter() - start
    rate = len(recording) / recording.loop_s
    return recording, wall, rate, _dropped(rig) - dropped_before


def run_experiment(
    make_rig: Callable[[], Rig],
    settings: LoopSettings,
    admittance: str,
    *,
    threshold_n: float | None = None,
    progress: Progress | None = None,
) -> dict[str, RunResult]:
    """admittance: "on", "off" or "compare". Each run gets a fresh rig from make_rig()."""
    labels = {"on": ["on"], "off": ["off"], "compare": ["off", "on"]}[admittance]
    raw = {}
    for label in labels:
        run_settings = replace(settings, admittance_enabled=label == "on")
        rig = make_rig()
        try:
            raw[label] = (run_settings, *run_once(rig, run_settings, label, progress))
        finally:
            rig.close()
    period = settings.trajectory.period_s
    why = ""
    try:
        if threshold_n is None:
            threshold_n = score(raw[labels[0]][1], period, None).force_threshold_n
    except MetricsWindowError as exc:  # the runs happened: say what they ran, not a metric
        why = str(exc)
    results = {}
    for label, (run_settings, rec, wall, rate, dropped) in raw.items():
        metrics = None if why else score(rec, period, threshold_n)
        results[label] = RunResult(label, run_settings, rec, metrics, wall, rate, dropped, why)
    return results


def change_pct(results: dict[str, RunResult]) -> dict[str, float | None]:
    """Percentage change of each bellow-averaged metric from off to on (None where a run has
    no metrics)."""
    off, on = results["off"].metrics, results["on"].metrics
    if off is None or on is None:
        return dict.fromkeys(off.mean if off is not None else METRIC_NAMES)
    return percent_change(off.mean, on.mean)
