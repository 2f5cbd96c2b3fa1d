"""Simulate a RunConfig with its live changes, in this process (a twin, not a stored run)."""

from __future__ import annotations

import time
from collections.abc import Callable

from backend.runconfig.build import loop_settings, simulated_rig
from backend.runconfig.model import RunConfig
from backend.runconfig.timeline import TimelineChange, apply_change, by_step
from loop.closed_loop import ClosedLoop, Recording, Sample

Progress = Callable[[float, str], None]


def simulate_run(
    config: RunConfig,
    timeline: tuple[TimelineChange, ...] = (),
    progress: Progress | None = None,
    stop_at_step: int | None = None,
) -> Recording:
    """Every step of `config` on its simulated rig, each live change applied just before its
    step (backend.runconfig.timeline, as the worker applies them). progress(fraction, text)
    about every 5 % of the run."""
    rig = simulated_rig(config)
    loop = ClosedLoop(rig, loop_settings(config))
    loop.stop_at_step = stop_at_step  # the source's last step (a replay plan's `steps`)
    changes = by_step(timeline)
    n = loop.settings.n_steps
    every = max(1, n // 20)
    samples: list[Sample] = []
    start = time.perf_counter()
    try:
        while not loop.done:
            for change in changes.get(loop.steps_done, ()):
                apply_change(loop, change)
            samples.append(loop.step())
            if progress is not None and loop.steps_done % every == 0:
                progress(loop.steps_done / n, f"simulated {loop.steps_done} of {n} steps")
    finally:
        rig.vent()
        rig.close()
    return Recording.from_samples(samples, time.perf_counter() - start)
