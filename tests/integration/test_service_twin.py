"""The lab's twin through the real server, worker and twin process: an identification run on a
perturbed simulated rig (truth hidden from the fit), its profile, the overlay of a paper run
on that profile, and runs that use the profile."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest
from sqlalchemy import create_engine
from sqlmodel import Session

from backend.runs.replay import plan_replay
from backend.storage import run_samples
from backend.storage.layout import PRECISION
from backend.twin.process.simulate import simulate_run

if TYPE_CHECKING:
    from harness import Service

HIDDEN = {"seed": 11, "options": {"perturbation": 0.3}}


def wait_job(service: Service, job: dict[str, Any], timeout_s: float = 120) -> dict[str, Any]:
    seen = [job["progress"]]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = service.client.get(f"/api/jobs/{job['id']}").json()
        seen.append(job["progress"])
        if job["state"] in ("done", "failed"):
            job["seen"] = seen
            return job
        time.sleep(0.05)
    raise AssertionError(f"job {job['id']} still {job['state']}")


@pytest.fixture(scope="module")
def identified(service: Service) -> dict[str, Any]:
    run = service.start_run(
        mode="identify",
        object="none",
        rate_hz=100.0,
        duration_s=60.0,
        realtime=False,
        simulation=HIDDEN,
    )
    run = service.wait_run(run["id"], timeout_s=300)
    assert run["status"] == "completed", run["reason"]
    response = service.client.post("/api/profiles", json={"run_id": run["id"], "name": "lab A"})
    assert response.status_code == 202, response.text
    job = wait_job(service, response.json())
    assert job["state"] == "done", job["error"]
    profile_id = job["result"]["profile_id"]
    profile = service.client.get(f"/api/profiles/{profile_id}").json()
    return {"run": run, "job": job, "profile": profile}


def test_an_identification_becomes_a_profile_with_its_sources(
    service: Service, identified: dict[str, Any]
) -> None:
    profile, job = identified["profile"], identified["job"]
    assert profile["name"] == "lab A" and profile["source_run_id"] == identified["run"]["id"]
    assert profile["rate_hz"] == 100.0
    bellows = profile["identification"]["bellows"]
    assert len(bellows) == 5
    for bellow in bellows:
        assert bellow["sources"]["stiffness_n_per_m"] == "data"
        assert bellow["sources"]["area_m2"] == "geometry"  # free space: A_b is not in the data
        assert bellow["sources"]["mass_kg"] in ("data", "default")
        assert bellow["ci95"]["stiffness_n_per_m"] > 0
    # progress was reported per bellow, and it only went up
    fractions = job["seen"]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    assert any(0.0 < p < 1.0 for p in fractions), fractions
    listed = service.client.get("/api/profiles").json()
    assert profile["id"] in [p["id"] for p in listed]
    table = service.client.get(f"/api/profiles/compare?ids={profile['id']}").json()
    stiff = [r for r in table["rows"] if r["parameter"] == "stiffness_n_per_m"]
    assert len(stiff) == 5 and stiff[0]["profiles"][0]["source"] == "data"


def test_the_overlay_of_a_paper_run_on_its_profile(
    service: Service, identified: dict[str, Any]
) -> None:
    profile_id = identified["profile"]["id"]
    run = service.start_run(
        object="gelatin-round", mode="custom", duration_s=60.0, realtime=False, simulation=HIDDEN
    )
    run = service.wait_run(run["id"], timeout_s=300)
    response = service.client.get(f"/api/runs/{run['id']}/twin?profile={profile_id}")
    assert response.status_code == 200, response.text
    twin = response.json()
    assert twin["plays"] == f"rig profile {profile_id}"
    assert twin["n_steps"] == 60 * 18
    signals = twin["signals"]
    assert signals["disp_m"]["worst"] < 0.05, signals["disp_m"]["nrmse"]
    assert signals["force_n"]["worst"] < 0.10, signals["force_n"]["nrmse"]
    assert len(signals["force_n"]["measured"]) == len(twin["t_s"])
    # the run's own simulated rig, as the twin without a profile: only the sensors' noise apart
    own = service.client.get(f"/api/runs/{run['id']}/twin").json()
    assert own["plays"] == "the simulated rig of seed 11"
    assert own["signals"]["disp_m"]["worst"] < signals["disp_m"]["worst"]


def test_runs_use_a_profile_as_the_controllers_model_and_the_simulated_rig(
    service: Service, identified: dict[str, Any]
) -> None:
    profile = identified["profile"]
    body = {
        "duration_s": 2.0,
        "realtime": False,
        "controller": {"profile_id": profile["id"]},
        "simulation": {"profile_id": profile["id"]},
    }
    run = service.wait_run(service.start_run(**body)["id"])
    assert run["status"] == "completed", run["reason"]
    config = run["config"]
    stiffness = [b["params"]["stiffness_n_per_m"] for b in profile["identification"]["bellows"]]
    assert [m["stiffness_n_per_m"] for m in config["controller"]["model"]] == stiffness
    assert [m["stiffness_n_per_m"] for m in config["simulation"]["models"]] == stiffness
    response = service.client.post("/api/runs", json={**body, "controller": {"profile_id": 999}})
    assert response.status_code == 422 and "999" in response.text


def test_the_twin_applies_live_changes_as_the_worker_does(service: Service) -> None:
    """simulate_run (the twin's loop) on a stored run's replay configuration gives its stored
    samples back (to the storage grid): the same live changes at the same steps."""
    run = service.start_run(object="gelatin-round", rate_hz=50.0, duration_s=4.0, realtime=True)
    service.wait_steps(run["id"], 50)
    gains = {"mass_kg": 8.0, "damping_n_s_per_m": 300.0, "stiffness_n_per_m": 4000.0}
    assert service.client.put(f"/api/runs/{run['id']}/admittance", json=gains).status_code == 200
    service.wait_steps(run["id"], 100)
    mode = {"mode": "postprandial"}
    assert service.client.put(f"/api/runs/{run['id']}/mode", json=mode).status_code == 200
    service.wait_run(run["id"])
    engine = create_engine(f"sqlite:///file:{service.db_path}?mode=ro&uri=true")
    with Session(engine) as session:
        plan = plan_replay(session, run["id"])
        _, _, stored = run_samples.read_samples(session.connection(), run_id=run["id"])
    engine.dispose()
    assert len(plan.timeline) == 2
    again = simulate_run(plan.config, plan.timeline)
    for name in ("disp_m", "force_n", "admit_ref_m", "pressure_cmd_pa"):
        tolerance = PRECISION[name].tolerance * 1.001
        np.testing.assert_allclose(again[name], stored[name], rtol=0, atol=tolerance)


def test_twin_and_profile_refusals_say_why(service: Service) -> None:
    assert service.client.get("/api/runs/999999/twin").status_code == 404
    short = service.wait_run(service.start_run(duration_s=1.0, realtime=False)["id"])
    response = service.client.get(f"/api/runs/{short['id']}/twin?profile=424242")
    assert response.status_code == 404 and "424242" in response.text
    response = service.client.post("/api/profiles", json={"run_id": short["id"]})
    assert response.status_code == 422 and "at least" in response.text
    assert response.json()["detail"][0]["loc"] == ["body", "run_id"]
    assert service.client.get("/api/jobs/0123456789ab").status_code == 404
    assert service.client.get("/api/profiles/compare?ids=424242").status_code == 404


def test_the_identify_and_twin_commands(service: Service, identified: dict[str, Any]) -> None:
    import subprocess
    import sys

    run_id = identified["run"]["id"]
    base = [sys.executable, "-m", "backend.cli.main"]
    url = ["--url", service.url]
    done = subprocess.run(
        [*base, "identify", str(run_id), "--name", "from the CLI", *url],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "(from the CLI) from run" in done.stdout and "bellow 5" in done.stdout
    assert "stiffness_n_per_m" in done.stdout and "data" in done.stdout
    profile_id = identified["profile"]["id"]
    twin = subprocess.run(
        [*base, "twin", str(run_id), "--profile", str(profile_id), *url],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert twin.returncode == 0, twin.stderr
    assert f"rig profile {profile_id}" in twin.stdout and "disp_m" in twin.stdout
