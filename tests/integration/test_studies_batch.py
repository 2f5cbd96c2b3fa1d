"""Balloons in a batch: every point's balloon evaluated together still gives each point's run."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from controller.admittance import AdmittanceGains
from hardware.batch_loop import run_batch
from hardware.closed_loop import LoopSettings, run_closed_loop
from hardware.simulated.objects import Balloon
from hardware.simulated.rig import SimulatedRig


def test_balloons_evaluated_together_equal_each_point_alone() -> None:
    base = LoopSettings(duration_s=12.0)
    stiff = Balloon(bulge_limit_v0=0.02)  # goes past its knee mid-run; plain balloons never do
    points = [
        (replace(base, gains=AdmittanceGains(stiffness_n_per_m=k)), obj, seed)
        for k, obj, seed in [
            (300.0, Balloon(), 1),
            (1000.0, Balloon(), 2),
            (3000.0, stiff, 3),
            (600.0, stiff, 4),
            (1000.0, Balloon(), 5),
        ]
    ]
    batch = run_batch([(s, SimulatedRig(obj, seed=seed)) for s, obj, seed in points])
    for (settings, obj, seed), result in zip(points, batch, strict=True):
        single = run_closed_loop(SimulatedRig(obj, seed=seed), settings)
        assert not result.aborted
        for name, values in single.fields.items():
            scale = max(float(np.abs(values).max()), 1e-12)
            assert np.abs(result.recording[name] - values).max() <= 1e-9 * scale, (seed, name)
