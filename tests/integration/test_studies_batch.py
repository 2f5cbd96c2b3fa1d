"""Points of a study in a batch: balloons evaluated together still give each point's run;
unstable points are reported and not run; points with actuator effects run alone."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from backend.runconfig.resolve import NoLookups, ServiceDefaults
from backend.studies import plan
from backend.studies.execute import PointTask, run_points
from backend.studies.spec import StudySpec
from controller.laws.admittance import AdmittanceGains
from hardware.simulated.objects import Balloon
from hardware.simulated.rig import SimulatedRig
from loop.batch_loop import run_batch
from loop.closed_loop import LoopSettings, run_closed_loop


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
        # Bit for bit: both paths share every operation (controller.laws.admittance.zoh_step), so
        # no BLAS kernel can round them apart.
        for name, values in single.fields.items():
            np.testing.assert_array_equal(result.recording[name], values, err_msg=f"{seed} {name}")


def test_unstable_points_are_not_run_and_points_with_valves_run_alone() -> None:
    spec = StudySpec.model_validate(
        {
            "space": {"stiffness_n_per_m": {"values": [600.0, 1200.0]}},
            "base": {"duration_s": 20, "controller": {"law": "paper"}},
            "variations": [
                # the paper law at its declared delay of one period: radius 1.06 (README)
                {"label": "delayed", "simulation": {"options": {"delay_steps": 1}}},
                {"label": "pwm valves", "simulation": {"options": {"valve": {"model": "pwm"}}}},
            ],
        }
    )  # fmt: skip
    tasks = [
        PointTask(
            plan.candidate_index(spec, c, s.index),
            plan.point_config(spec, s, p, ServiceDefaults(), NoLookups()).to_dict(),
        )
        for c, p in enumerate(plan.grid_candidates(spec.space))
        for s in plan.scenarios(spec)
    ]
    outcomes = {o.index: o for o in run_points(tasks)}
    for c in range(2):
        delayed = outcomes[plan.candidate_index(spec, c, 0)]
        assert delayed.status == "unstable" and delayed.metrics is None and delayed.sim_s == 0
        assert delayed.spectral_radius is not None and delayed.spectral_radius > 1.0
        valves = outcomes[plan.candidate_index(spec, c, 1)]
        assert valves.status == "done" and valves.batched is False
        assert valves.spectral_radius is not None and valves.spectral_radius < 1.0
        assert valves.metrics is not None and valves.metrics["mean_force_n"] > 0
