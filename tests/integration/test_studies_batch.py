"""Points of a study in a batch: unstable points are reported and not run; points with actuator
effects run alone. (That a batched point equals its single run, balloons included, is
tests/unit/loop/test_batch_loop.py's test.)"""

from __future__ import annotations

from backend.runconfig.resolve import NoLookups, ServiceDefaults
from backend.studies import plan
from backend.studies.execute import PointTask, run_points
from backend.studies.spec import StudySpec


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
