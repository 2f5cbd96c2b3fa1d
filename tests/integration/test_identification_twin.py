"""Identification proved on hidden truth: twins whose bellows are perturbed by up to ±30 %, with
sensor noise and quantisation, identified from one `identify` run at 100 Hz (bench/
bench_identification.py prints the same figures for ten seeds)."""

from __future__ import annotations

import numpy as np
import pytest

from controller.identification.common import nrmse
from controller.identification.excitation import identification_wave
from controller.identification.rig_profile import RigIdentification, identify
from controller.model.params import BellowParams
from controller.motion.trajectory import custom
from hardware.simulated.rig import SimulatedRig, SimulationOptions
from loop.closed_loop import LoopSettings, Recording, run_closed_loop

DESIGN = BellowParams(travel_max_m=31.2e-3)
HIDDEN = SimulationOptions(perturbation=0.3)
RATE_HZ = 100.0


def _identify(seed: int) -> tuple[SimulatedRig, RigIdentification]:
    rig = SimulatedRig("none", seed=seed, options=HIDDEN)
    settings = LoopSettings(
        rate_hz=RATE_HZ,
        duration_s=60.0,
        trajectory=identification_wave(DESIGN, RATE_HZ, seed=seed),
        admittance_enabled=False,
    )
    rec = run_closed_loop(rig, settings)
    return rig, identify(
        1 / RATE_HZ,
        rec["pressure_cmd_pa"],
        rec["disp_m"],
        rec["force_n"],
        rec["pressure_pa"],
        DESIGN,
    )


def _truth_ratio(rig: SimulatedRig, name: str, i: int) -> float:
    """What the data can fix: mechanics as ratios to A_b, the regulator as it is."""
    if name in ("pressure_lag_s", "regulator_gain"):
        return float(getattr(rig, name)[i])
    return float(getattr(rig, name)[i] / rig.area_m2[i])


def _paper_run(rig: SimulatedRig, model: tuple[BellowParams, ...] | None) -> Recording:
    settings = LoopSettings(
        duration_s=60.0, trajectory=custom(), admittance_enabled=False, model=model
    )
    return run_closed_loop(rig, settings)


@pytest.fixture(scope="module", params=[21, 22])
def identified(request: pytest.FixtureRequest) -> tuple[int, SimulatedRig, RigIdentification]:
    rig, ident = _identify(request.param)
    return request.param, rig, ident


def test_every_identified_parameter_is_within_5_percent(identified) -> None:
    _seed, rig, ident = identified
    checked = 0
    for i, bellow in enumerate(ident.bellows):
        for name, source in bellow.sources.items():
            if source != "data" or name in ("regulator_offset_pa", "area_m2"):
                continue
            value = getattr(bellow.params, name)
            estimate = (
                value
                if name in ("pressure_lag_s", "regulator_gain")
                else value / (bellow.params.area_m2)
            )
            assert estimate == pytest.approx(_truth_ratio(rig, name, i), rel=0.05), (i, name)
            checked += 1
        # Free space: A_b from the geometry, and said so.
        assert bellow.sources["area_m2"] == "geometry"
    assert checked >= 5 * 4  # k0, k2, c and τ_p of every bellow at least


def test_the_identified_profile_tracks_better_than_the_defaults(identified) -> None:
    seed, _rig, ident = identified
    errors = []
    for model in (None, ident.models):
        rig = SimulatedRig("gelatin-round", seed=seed, options=HIDDEN)
        rec = _paper_run(rig, model)
        keep = rec.t_s >= 10.0
        errors.append(float(np.sqrt(np.mean((rec["disp_m"] - rec["ref_m"])[keep] ** 2))))
    default_rms, identified_rms = errors
    assert identified_rms < default_rms


def test_the_twin_of_the_profile_overlays_the_measurement(identified) -> None:
    """A 60 s paper run with the round gelatin on the hidden rig, against the same run on a
    simulated rig set to the identified profile (other noise): NRMSE < 5 % (x), < 10 % (F)."""
    seed, _rig, ident = identified
    measured = _paper_run(SimulatedRig("gelatin-round", seed=seed, options=HIDDEN), None)
    twin_rig = SimulatedRig("gelatin-round", seed=seed + 1000, models=ident.models)
    simulated = _paper_run(twin_rig, None)
    keep = measured.t_s >= 10.0
    for i in range(5):
        x = nrmse(measured["disp_m"][keep, i], simulated["disp_m"][keep, i])
        f = nrmse(measured["force_n"][keep, i], simulated["force_n"][keep, i])
        assert x < 0.05 and f < 0.10, (i, x, f)
