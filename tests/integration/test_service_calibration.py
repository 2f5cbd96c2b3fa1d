"""Calibration on real runs: fit the three-phase model to a run's loading samples (contact point
estimated from the force onset), to an uploaded CSV, and use a stored fit as a run's object."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from controller.contact.model import GELATIN_ROUND, force_smooth
from hardware.simulated.objects import ROUND_CONTACT_M

if TYPE_CHECKING:
    from harness import Service


@pytest.fixture(scope="module")
def loading_run(service: Service) -> dict[str, Any]:
    # Admittance off: the bellows press the object by the full stroke, through all three phases.
    run = service.start_run(
        object="gelatin-round",
        mode="custom",
        duration_s=40.0,
        rate_hz=40.0,
        realtime=False,
        admittance={"enabled": False},
    )
    ended = service.wait_run(run["id"])
    assert ended["status"] == "completed"
    return ended


def check_curve(cal: dict[str, Any]) -> None:
    curve = cal["curve"]
    grid = np.array(curve["delta_m"])
    assert grid.size == 200 and grid[0] == 0.0
    for name in ("three_phase", "linear", "power_law", "piecewise_linear"):
        assert len(curve["force_n"][name]) == grid.size
        assert name in cal["r2"]
    assert len(curve["data"]["delta_m"]) == len(curve["data"]["force_n"]) > 10
    # the drawn samples are a subset of the ones fitted, and their count is the fit's
    assert curve["n_fitted"] == cal["n_points"] >= curve["n_drawn"] == len(curve["data"]["delta_m"])
    low, high = curve["data_range_m"]
    assert low <= min(curve["data"]["delta_m"]) and max(curve["data"]["delta_m"]) <= high
    # baselines only over the data's δ range (no hook at δ = 0); the three-phase law from 0
    for name in ("linear", "power_law", "piecewise_linear"):
        values = curve["force_n"][name]
        outside = (grid < low) | (grid > high)
        assert all(v is None for v, out in zip(values, outside, strict=True) if out)
        assert all(v is not None for v, out in zip(values, outside, strict=True) if not out)
    assert all(v is not None for v in curve["force_n"]["three_phase"])


def test_fit_to_a_run_finds_the_contact_point_and_the_force_law(
    service: Service, loading_run: dict[str, Any]
) -> None:
    response = service.client.post(
        "/api/calibrations", json={"name": "round from run", "run_id": loading_run["id"]}
    )
    assert response.status_code == 201, response.text
    cal = response.json()
    assert cal["source"] == f"run:{loading_run['id']}"
    np.testing.assert_allclose(cal["contact_m"], ROUND_CONTACT_M, atol=0.4e-3)
    assert cal["r2"]["three_phase"] > 0.95
    check_curve(cal)
    # The fitted law against the object's true law over the compressions the run reached.
    delta = np.linspace(0.5e-3, max(cal["curve"]["data"]["delta_m"]), 20)
    fitted = np.array(force_smooth_from(cal["params"], delta))
    truth = force_smooth(GELATIN_ROUND, delta)
    assert np.abs(fitted - truth).max() < 0.15 * truth.max()
    listed = service.client.get("/api/calibrations").json()
    assert cal["id"] in [c["id"] for c in listed]


def force_smooth_from(params: dict[str, float], delta: np.ndarray) -> np.ndarray:
    from controller.contact.model import ThreePhaseParams

    return force_smooth(ThreePhaseParams.from_dict(params), delta)


def test_fit_to_an_uploaded_csv_and_run_on_it(service: Service) -> None:
    rng = np.random.default_rng(3)
    delta_mm = np.sort(rng.uniform(0.02, 8.0, 1500))
    force = force_smooth(GELATIN_ROUND, delta_mm * 1e-3) * (1 + 0.02 * rng.standard_normal(1500))
    text = "delta_mm,force_n\n" + "".join(
        f"{d:.6f},{f:.6f}\n" for d, f in zip(delta_mm, force, strict=True)
    )
    files = {"file": ("round.csv", text.encode(), "text/csv")}
    response = service.client.post(
        "/api/calibrations",
        data={"name": "round csv", "contact_m": str(ROUND_CONTACT_M)},
        files=files,
    )
    assert response.status_code == 201, response.text
    cal = response.json()
    assert cal["source"] == "csv" and cal["n_points"] == 1500
    assert cal["r2"]["three_phase"] > 0.99
    assert cal["r2"]["three_phase"] >= cal["r2"]["linear"]
    check_curve(cal)
    grid = np.array(cal["curve"]["delta_m"])
    np.testing.assert_allclose(
        cal["curve"]["force_n"]["three_phase"],
        force_smooth(GELATIN_ROUND, grid),
        rtol=0.1,
        atol=0.02,
    )
    # The stored fit as the object of a simulated run: it must behave like the gelatin itself.
    common = dict(mode="custom", duration_s=20.0, realtime=False)
    on_fit = service.wait_run(service.start_run(object=f"calibration:{cal['id']}", **common)["id"])
    on_gel = service.wait_run(service.start_run(object="gelatin-round", **common)["id"])
    assert on_fit["status"] == on_gel["status"] == "completed"
    assert on_fit["config"]["object"]["kind"] == "calibration"
    assert on_fit["metrics"]["mean_force_n"] == pytest.approx(
        on_gel["metrics"]["mean_force_n"], rel=0.1
    )
    assert on_fit["metrics"]["mean_force_n"] > 0.05
