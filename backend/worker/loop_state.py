"""The run in progress inside the worker: its loop, rig, pacer and the batch being filled."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.runconfig.build import loop_settings
from backend.runconfig.timeline import by_step
from backend.worker.messages import BATCH_COLUMNS, N_BELLOWS, RunSpec
from backend.worker.suspension import Suspension, Watch
from hardware.pacing import DeadlinePacer
from hardware.rig import Rig, line_service
from loop.closed_loop import SAMPLE_FIELDS, ClosedLoop


class WorkerRun:
    """The run in progress inside the worker (the server's record of it is
    backend.runs.live_run.LiveRun). A pacer paces it when it is real time, and always on a rig
    with a line (a serial rig cannot run faster than its line: as-fast-as-possible means at the
    rate)."""

    def __init__(self, spec: RunSpec, rig: Rig) -> None:
        self.spec = spec
        self.rig = rig
        self.line = line_service(rig)
        self.loop = ClosedLoop(rig, loop_settings(spec.config))
        self.loop.stop_at_step = spec.stop_at_step
        paced = spec.realtime or self.line is not None
        self.pacer = DeadlinePacer(self.loop.settings.dt_s) if paced else None
        self.timeline = by_step(spec.timeline)
        policy = spec.config.suspension
        self.watch: Watch | None = None
        if spec.supervised and policy.enabled:
            self.watch = Watch(
                policy,
                self.loop.settings.dt_s,
                self.loop.settings.force_limit_n,
                self.loop.pressure_measured,
            )
        self.suspension: Suspension | None = None
        self.batch = np.empty((spec.batch_steps, BATCH_COLUMNS))
        self.n_batch = 0
        self.batch_start = 0
        self.last_flush_s = time.perf_counter()
        self.started_s = time.perf_counter()


def first_bad_field(row: NDArray[np.float64]) -> str:
    """Name (and bellow) of the first non-finite value of a packed batch row."""
    i = int(np.flatnonzero(~np.isfinite(row))[0])
    if i == 0:
        return "t_s"
    field, bellow = divmod(i - 1, N_BELLOWS)
    return f"{SAMPLE_FIELDS[field]} (bellow {bellow})"


def loop_stats(live: WorkerRun) -> dict[str, Any]:
    """Steps, achieved rate and (paced) jitter p99, missed deadlines; dropped frames."""
    stats: dict[str, Any] = {"steps": live.loop.steps_done}
    if live.pacer is not None:
        stats.update(live.pacer.stats())
    else:
        elapsed = time.perf_counter() - live.started_s
        stats["achieved_rate_hz"] = live.loop.steps_done / elapsed if elapsed else 0.0
    dropped = getattr(getattr(live.rig, "stats", None), "frames_dropped", None)
    stats["frames_dropped"] = dropped
    return stats
