"""A batched study point equals the same point run alone by `antrum simulate` (a subprocess,
the command a lab runs), every metric to float tolerance, at the same force threshold."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from backend.runconfig.resolve import NoLookups, ServiceDefaults
from backend.studies import plan
from backend.studies.execute import PointTask, run_points
from backend.studies.spec import StudySpec
from controller.evaluation.metrics import METRIC_NAMES

ANTRUM = Path(sys.executable).with_name("antrum")
STIFFNESS = (350.0, 900.0, 2500.0)


def simulate(obj: str, seed: int, admittance: str, *extra: str) -> dict:
    cmd = [str(ANTRUM), "simulate", "--object", obj, "--seed", str(seed), "--duration-s", "20",
           "--admittance", admittance, "--json", *extra]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True)
    return dict(json.loads(out.stdout)[admittance])


def test_batched_points_equal_antrum_simulate_run_alone() -> None:
    spec = StudySpec.model_validate(
        {
            "space": {"stiffness_n_per_m": {"values": list(STIFFNESS)}},
            "objects": ["gelatin-irregular", "balloon"],
            "seeds": [3],
            "base": {"duration_s": 20},
        }
    )
    scenarios = plan.scenarios(spec)
    defaults, lookups = ServiceDefaults(), NoLookups()
    baselines = run_points(
        [PointTask(s.index, plan.point_config(spec, s, None, defaults, lookups).to_dict())
         for s in scenarios]
    )  # fmt: skip
    tasks = [
        PointTask(
            plan.candidate_index(spec, c, s.index),
            plan.point_config(spec, s, {"stiffness_n_per_m": k}, defaults, lookups).to_dict(),
            baselines[s.index].force_threshold_n,
        )
        for c, k in enumerate(STIFFNESS)
        for s in scenarios
    ]
    batched = run_points(tasks)  # all six in one batched loop
    assert all(o.batched and o.status == "done" for o in batched)
    for s, base in zip(scenarios, baselines, strict=True):
        alone = simulate(s.object, s.seed, "off")
        assert base.force_threshold_n == alone["force_threshold_n"]
        for name in METRIC_NAMES:
            assert base.metrics[name] == alone[name], name  # bit for bit
    for s, base in zip(scenarios, baselines, strict=True):  # each object's middle candidate
        threshold = base.force_threshold_n
        outcome = next(o for o in batched if o.index == plan.candidate_index(spec, 1, s.index))
        extra = ("--stiffness-n-per-m", "900", "--threshold-n", repr(threshold))
        alone = simulate(s.object, s.seed, "on", *extra)
        assert alone["force_threshold_n"] == outcome.force_threshold_n == threshold
        for name in METRIC_NAMES:
            assert outcome.metrics[name] == alone[name], name
