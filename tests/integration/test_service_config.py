"""GET /api/config/defaults and /api/objects: what the page is told is what a run gets."""

from __future__ import annotations

from typing import TYPE_CHECKING

import pytest

from backend.runconfig.model import MAX_RATE_HZ, MIN_RATE_HZ
from backend.studies.spec import MAX_POINT_DURATION_S, StudyBase
from controller.laws.design import DEFAULT_RATE_HZ
from hardware.rig import N_BELLOWS
from hardware.simulated.objects import OBJECT_NAMES

if TYPE_CHECKING:
    from harness import Service


@pytest.mark.parametrize("mode", ["fasting", "postprandial", "custom"])
def test_a_bare_request_gets_the_defaults_the_service_states(service: Service, mode: str) -> None:
    defaults = service.client.get("/api/config/defaults").json()
    assert defaults["n_bellows"] == N_BELLOWS
    run = service.start_run(mode=mode, realtime=False, duration_s=1.0)
    service.wait_run(run["id"])
    expected = {**defaults["modes"][mode], "realtime": False, "duration_s": 1.0}
    assert run["config"] == expected


def test_the_defaults_state_the_limits_the_service_enforces(service: Service) -> None:
    limits = service.client.get("/api/config/defaults").json()["limits"]
    too_long = limits["duration_s"]["maximum"] * 2
    response = service.client.post("/api/runs", json={"duration_s": too_long})
    assert response.status_code == 422 and "duration_s" in response.text
    noise = limits["simulation_options"]["force_noise_n"]["maximum"]
    body = {"realtime": False, "duration_s": 0.5, "simulation": {"options": {}}}
    body["simulation"]["options"]["force_noise_n"] = noise * 1.5
    response = service.client.post("/api/runs", json=body)
    assert response.status_code == 422 and "force_noise_n" in response.text
    body["simulation"]["options"]["force_noise_n"] = noise
    assert service.client.post("/api/runs", json=body).status_code == 201
    assert "proportional" in limits["valve_models"] and "offset-free" in limits["laws"]


def test_the_defaults_state_a_studys_rate_and_duration(service: Service) -> None:
    base = service.client.get("/api/config/defaults").json()["study_base"]
    assert base["rate_hz"]["default"] == DEFAULT_RATE_HZ
    assert base["rate_hz"]["maximum"] == MAX_RATE_HZ and base["rate_hz"]["minimum"] == MIN_RATE_HZ
    assert base["duration_s"]["maximum"] == MAX_POINT_DURATION_S
    assert StudyBase().duration_s == base["duration_s"]["default"]


def test_the_objects_are_the_presets_then_the_calibrations(service: Service) -> None:
    listed = service.client.get("/api/objects").json()
    presets = [o for o in listed["data"] if o["kind"] == "preset"]
    assert [o["name"] for o in presets] == list(OBJECT_NAMES)
    round_gel = next(o for o in presets if o["name"] == "gelatin-round")
    assert round_gel["contact_m"] == pytest.approx([14.75e-3] * N_BELLOWS)
    assert all(o["description"] for o in presets)
    response = service.client.post("/api/runs", json={"object": "gelatin-square"})
    assert response.status_code == 422 and "gelatin-round" in response.text
