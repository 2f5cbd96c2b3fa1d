"""What a Dask worker runs: a chunk of a study's points, batched, scored, returned as figures.

This module is the whole of a study on the worker side, and it imports only the run
configuration, the loop, the hardware layer and the controller (no database, no web framework), so
any `dask worker` with Antrum installed can run it. Per chunk:

1. each point's RunConfig becomes the loop's settings and its simulated rig (backend.runconfig);
2. the pre-run check of its sampled loop (controller.evaluation.loop_check, the spectral radius at
the
   rig's declared delay): a point whose loop is unstable is reported `unstable` and not run;
3. the stable points are grouped by `loop.batch_loop.batch_key` and each group runs in one
   batched numpy loop (every point computes what it would alone); points with actuator effects
   (valves, friction, latency) cannot be batched and run alone (`run_closed_loop`), which the
   outcome says (batched False);
4. each recording is scored with `loop.experiment.score` over the run after its first
   reference period, at the threshold given with the point (its scenario's baseline's), or at
   its own (a baseline: half the peak of its bellow-averaged force).

A point whose force passes the limit is `aborted` (as a run would be); a point that raises is
`failed` with the error, and its batch is re-run point by point so the others still count.
The computing thread runs at nice STUDY_NICE: a study never competes with the rig's loop.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import socket
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from backend.runconfig.build import loop_settings, simulated_rig
from backend.runconfig.model import RunConfig
from controller.evaluation.loop_check import check_loop
from controller.evaluation.metrics import METRIC_NAMES
from hardware.errors import SafetyLimitError
from hardware.simulated.rig import SimulatedRig
from loop.batch_loop import batch_key, run_batch
from loop.closed_loop import LoopSettings, Recording, run_closed_loop
from loop.experiment import score

#: The niceness of a study's computing threads (only ever raised: never above the caller).
STUDY_NICE = 10
STATUSES = ("pending", "done", "unstable", "refused", "aborted", "failed")


@dataclass(frozen=True)
class PointTask:
    """One point to run: its index in the study, its RunConfig (JSON) and the force threshold
    (N) to score it at (None: its own, for a baseline)."""

    index: int
    config: dict[str, Any]
    threshold_n: float | None = None


@dataclass(frozen=True)
class PointOutcome:
    """What a point came to. metrics: every METRIC_NAMES bellow average (SI) at
    force_threshold_n; spectral_radius: the pre-run check's; cpu_s: its share of its batch's
    thread time; sim_s: simulated seconds; worker: host:pid that ran it."""

    index: int
    status: str
    reason: str = ""
    metrics: dict[str, float] | None = None
    force_threshold_n: float | None = None
    spectral_radius: float | None = None
    batched: bool = True
    cpu_s: float = 0.0
    sim_s: float = 0.0
    worker: str = field(default_factory=lambda: f"{socket.gethostname()}:{os.getpid()}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


#: glibc's mallopt parameters, and what a study's worker sets them to (`keep_heap`).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD_BYTES = 32 * 2**20
TRIM_THRESHOLD_BYTES = 128 * 2**20
_heap_kept = False


def keep_heap() -> None:
    """Let this process reuse freed heap for the batch's numpy temporaries (glibc only).

    Dask's nanny starts its workers with MALLOC_TRIM_THRESHOLD_=65536 so they hand memory back
    to the OS. Setting that threshold turns off glibc's dynamic mmap threshold, so every array
    over 128 KiB (a batch's per-step temporaries are) is a fresh mmap of zeroed pages: the
    batched loop ran 4.5x slower in a worker (26.3 against 5.8 CPU-s for 100 points). A fixed
    mmap threshold of 32 MiB and trim threshold of 128 MiB restore reuse; a worker then keeps
    at most about 128 MiB of freed heap. Elsewhere (no glibc) this does nothing.
    """
    global _heap_kept
    if _heap_kept:
        return
    _heap_kept = True
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
        libc.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
    except (OSError, AttributeError):  # not glibc: its allocator has no such switch
        pass


def lower_priority() -> None:
    """Raise this thread's niceness to STUDY_NICE (Linux: niceness is per thread)."""
    try:
        if os.getpriority(os.PRIO_PROCESS, 0) < STUDY_NICE:
            os.setpriority(os.PRIO_PROCESS, 0, STUDY_NICE)
    except (OSError, AttributeError):  # not permitted, or not a POSIX system: run as we are
        pass


@dataclass
class _Point:
    task: PointTask
    config: RunConfig
    settings: LoopSettings
    rig: SimulatedRig
    radius: float = math.nan


def _radius(point: _Point, cache: dict[str, float]) -> float:
    """The spectral radius of the point's sampled loop at its rig's declared delay, cached by
    what the check depends on (controller, rate, limits, wave, duration, sensing, delay)."""
    measured = point.rig.read().pressure_pa is not None
    delay_s = round(point.rig.declared_delay_s(point.settings.dt_s), 4)  # as ClosedLoop does
    c = point.task.config
    parts = [c["controller"], c["rate_hz"], c["duration_s"], c["trajectory"], c["limits"]]
    key = json.dumps([*parts, measured, delay_s], sort_keys=True)
    if key not in cache:
        config = point.settings.controller_config(measured, delay_s)
        cache[key] = check_loop(config, margins=False).spectral_radius
    return cache[key]


def _outcome(point: _Point, status: str, reason: str = "", **values: Any) -> PointOutcome:
    return PointOutcome(point.task.index, status, reason, spectral_radius=point.radius, **values)


def _scored(
    point: _Point, recording: Recording, aborted: str, cpu_s: float, batched: bool
) -> PointOutcome:
    """The outcome of a recorded point (aborted: why it stopped early, if it did)."""
    common: dict[str, Any] = {
        "cpu_s": cpu_s,
        "sim_s": len(recording) * point.settings.dt_s,
        "batched": batched,
    }
    if aborted:
        return _outcome(point, "aborted", aborted, **common)
    try:
        metrics = score(recording, point.config.trajectory.period_s, point.task.threshold_n)
    except ValueError as exc:
        return _outcome(point, "failed", f"metrics: {exc}", **common)
    means = {name: float(metrics.mean[name]) for name in METRIC_NAMES}
    if not all(math.isfinite(v) for v in means.values()):
        return _outcome(point, "failed", f"non-finite metrics {means}", **common)
    return _outcome(
        point, "done", metrics=means, force_threshold_n=metrics.force_threshold_n, **common
    )


def _alone(point: _Point) -> PointOutcome:
    """One point on its own rig, as `antrum simulate` runs it."""
    start = time.thread_time()
    try:
        recording = run_closed_loop(point.rig, point.settings)
    except SafetyLimitError as exc:
        cpu = time.thread_time() - start
        return _outcome(point, "aborted", str(exc), cpu_s=cpu, batched=False)
    except (ValueError, ArithmeticError) as exc:
        cpu = time.thread_time() - start
        reason = f"{type(exc).__name__}: {exc}"[:2000]
        return _outcome(point, "failed", reason, cpu_s=cpu, batched=False)
    return _scored(point, recording, "", time.thread_time() - start, batched=False)


def _batch(points: list[_Point]) -> list[PointOutcome]:
    """Points of one batch_key in one batched loop; on an error, each alone on a new rig."""
    start = time.thread_time()
    try:
        results = run_batch([(p.settings, p.rig) for p in points])
    except (ValueError, ArithmeticError):
        return [_alone(replace(p, rig=simulated_rig(p.config))) for p in points]
    share = (time.thread_time() - start) / len(points)
    return [
        _scored(p, r.recording, r.aborted, share, True)
        for p, r in zip(points, results, strict=True)
    ]


def run_points(tasks: list[PointTask]) -> list[PointOutcome]:
    """Run a chunk of points (module docstring); one outcome per task, in task order."""
    lower_priority()
    keep_heap()
    outcomes: dict[int, PointOutcome] = {}
    radii: dict[str, float] = {}
    alone: list[_Point] = []
    batches: dict[tuple[object, ...], list[_Point]] = {}
    for task in tasks:
        config = RunConfig.from_dict(task.config)
        point = _Point(task, config, loop_settings(config), simulated_rig(config))
        point.radius = _radius(point, radii)
        if not point.radius < 1.0:
            reason = f"the sampled loop is unstable: spectral radius {point.radius:.4g} >= 1"
            outcomes[task.index] = _outcome(point, "unstable", reason)
        elif point.rig.options.effects_on:
            alone.append(point)
        else:
            batches.setdefault(batch_key(point.settings, point.rig), []).append(point)
    for point in alone:
        outcomes[point.task.index] = _alone(point)
    for members in batches.values():
        for outcome in _batch(members):
            outcomes[outcome.index] = outcome
    return [outcomes[t.index] for t in tasks]
