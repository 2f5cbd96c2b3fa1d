"""The jobs the twin process runs (backend.twin.process.pool): plain functions of picklable
values."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.runconfig.build import loop_bellow
from backend.runconfig.model import RunConfig
from backend.runconfig.timeline import TimelineChange
from backend.twin.process.config import plays, twin_config
from backend.twin.process.overlay import overlay
from backend.twin.process.simulate import simulate_run
from controller.identification.rig_profile import identify
from controller.model.params import BellowParams

FloatArray = NDArray[np.float64]
Progress = Callable[[float, str], None]


def identify_task(
    config: dict[str, Any],
    command_pa: FloatArray,
    disp_m: FloatArray,
    force_n: FloatArray,
    pressure_pa: FloatArray | None,
    *,
    progress: Progress,
) -> dict[str, Any]:
    """The identification of a stored run (controller.identification.rig_profile.identify) as
    stored in a profile, on the design bellow with the run's limits."""
    run = RunConfig.from_dict(config)

    def per_bellow(done: int, total: int) -> None:
        progress(done / total, f"bellow {done} of {total} identified")

    result = identify(
        1.0 / run.rate_hz, command_pa, disp_m, force_n, pressure_pa, loop_bellow(run), per_bellow
    )
    return result.to_dict()


def twin_task(
    config: dict[str, Any],
    timeline: tuple[TimelineChange, ...],
    steps: int,
    profile_id: int | None,
    models: tuple[BellowParams, ...] | None,
    stored_steps: NDArray[np.int64],
    t_s: FloatArray,
    measured: dict[str, FloatArray],
    pressure_measured: bool,
    *,
    progress: Progress,
) -> dict[str, Any]:
    """Simulate the run's twin and score it against the measurement
    (backend.twin.process.overlay)."""
    source = RunConfig.from_dict(config)
    twin = twin_config(source, steps, profile_id, models)
    recording = simulate_run(twin, timeline, progress, stop_at_step=steps)
    result = overlay(stored_steps, t_s, measured, recording, pressure_measured=pressure_measured)
    result["plays"] = plays(source, profile_id)
    result["profile_id"] = profile_id
    result["simulated_s"] = recording.loop_s
    return result
