"""Simulated runs as the worker packs them: (N, 36) rows of t_s and every field of every bellow."""

from __future__ import annotations

import numpy as np

from backend.worker.messages import BATCH_COLUMNS, pack_row
from controller.motion.trajectory import custom
from hardware.simulated.rig import SimulatedRig
from loop.closed_loop import ClosedLoop, LoopSettings


def simulate_rows(
    *, admittance: bool, duration_s: float, seed: int, rate_hz: float, frequency_hz: float
) -> np.ndarray:
    """A packed recording of a simulated run on the round gelatin."""
    settings = LoopSettings(
        rate_hz=rate_hz,
        duration_s=duration_s,
        trajectory=custom(frequency_hz=frequency_hz),
        admittance_enabled=admittance,
    )
    rig = SimulatedRig("gelatin-round", seed=seed)
    loop = ClosedLoop(rig, settings)
    rows = np.empty((settings.n_steps, BATCH_COLUMNS))
    for k in range(settings.n_steps):
        pack_row(rows[k], loop.step())
    rig.close()
    return rows
