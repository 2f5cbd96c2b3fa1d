"""A study's points run in one batch compute what each computes alone (antrum simulate's path)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controller.laws.admittance import AdmittanceGains
from controller.model.params import BellowParams
from controller.motion.trajectory import custom, peristaltic_phases, preset
from hardware.errors import SafetyLimitError
from hardware.simulated.objects import Balloon, ContactObject
from hardware.simulated.rig import SimulatedRig, SimulationOptions
from loop.batch_loop import batch_key, run_batch
from loop.closed_loop import LoopSettings, run_closed_loop


def _points() -> list[tuple[LoopSettings, str | ContactObject, int, dict]]:
    base = LoopSettings(duration_s=25.0)
    profile = tuple(
        replace(base.bellow, stiffness_n_per_m=60.0 * s, pressure_lag_s=0.2 * s)
        for s in (0.9, 0.95, 1.0, 1.05, 1.1)
    )
    return [
        (replace(base, gains=AdmittanceGains(stiffness_n_per_m=400.0)), "gelatin-round", 1, {}),
        (replace(base, admittance_enabled=False), "gelatin-irregular", 2, {}),
        (
            replace(base, trajectory=custom(frequency_hz=0.15, phase_rad=peristaltic_phases())),
            "none",
            3,
            {},
        ),
        (
            replace(base, trajectory=preset("postprandial"), model=profile),
            "gelatin-round",
            4,
            {"models": profile},
        ),
        (
            replace(base, gains=AdmittanceGains(mass_kg=5.0, damping_n_s_per_m=90.0)),
            "balloon",
            5,
            {},
        ),
        (replace(base, force_limit_n=0.3), "gelatin-round", 6, {}),  # aborts on the gel
        # Balloons evaluated together (batch._BalloonGroup), equal ones and ones past the knee
        # of their membrane mid-run (plain balloons never are), each with its own gains.
        *(
            (replace(base, gains=AdmittanceGains(stiffness_n_per_m=k)), obj, seed, {})
            for k, obj, seed in [
                (300.0, Balloon(), 7),
                (1000.0, Balloon(), 8),
                (3000.0, Balloon(bulge_limit_v0=0.02), 9),
                (600.0, Balloon(bulge_limit_v0=0.02), 10),
            ]
        ),
    ]


def _rig(obj: str | ContactObject, seed: int, extra: dict) -> SimulatedRig:
    return SimulatedRig(obj, seed=seed, **extra)


def test_batched_points_equal_their_single_runs_bit_for_bit() -> None:
    """The one test that holds the batch twins to the single run, point by point and sample by
    sample: BatchRig to SimulatedRig (plant, objects, noise), AdmittanceBank to
    AdmittanceFilter (each point's gains, or off) and run_batch to ClosedLoop (references, the
    law over 5N bellows, the safety abort)."""
    points = _points()
    batch = run_batch([(s, _rig(o, seed, extra)) for s, o, seed, extra in points])
    for (settings, obj, seed, extra), result in zip(points, batch, strict=True):
        try:
            single = run_closed_loop(_rig(obj, seed, extra), settings)
            aborted = ""
        except SafetyLimitError as exc:
            aborted = str(exc)
            single = None
        assert result.aborted == aborted, obj
        if single is None:
            assert 0 < len(result.recording) < settings.n_steps
            continue
        assert len(result.recording) == len(single)
        np.testing.assert_array_equal(result.recording.t_s, single.t_s)
        # Bit for bit: both paths share every operation (controller.laws.admittance.zoh_step), so
        # no BLAS kernel can round them apart.
        for name, values in single.fields.items():
            np.testing.assert_array_equal(result.recording[name], values, err_msg=f"{obj} {name}")


def test_points_that_cannot_share_a_batch_are_refused() -> None:
    a = (LoopSettings(duration_s=5.0), SimulatedRig("none", seed=1))
    b = (LoopSettings(duration_s=5.0, rate_hz=50.0), SimulatedRig("none", seed=2))
    assert batch_key(*a) != batch_key(*b)
    with pytest.raises(ValueError, match="batch_key"):
        run_batch([a, b])
    effects = SimulationOptions(stiction_n=0.05, coulomb_n=0.03)
    with pytest.raises(ValueError, match="actuator effects"):
        run_batch([(LoopSettings(duration_s=5.0), SimulatedRig("none", options=effects))])


def test_profile_models_must_keep_the_design_travel() -> None:
    short = tuple(BellowParams() for _ in range(5))  # travel 20.8 mm, the loop's is 31.2 mm
    settings = LoopSettings(duration_s=2.0, model=short)
    with pytest.raises(ValueError, match="limits and travel"):
        run_batch([(settings, SimulatedRig("none", seed=1))])
