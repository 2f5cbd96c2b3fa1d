"""Live control of a real-time run through the API: gains and mode take effect (seen in the
stored samples) and are recorded as events; stop, emergency stop, 409s, concurrent starts."""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from backend.storage.layout import PRECISION
from controller.motion.trajectory import fasting

if TYPE_CHECKING:
    from harness import Service

RATE_HZ = 50.0
# A fast wave reaches the round gelatin (x_c = 14.75 mm) after 0.64 s: the admittance acts early.
LIVE = dict(
    object="gelatin-round",
    mode="custom",
    rate_hz=RATE_HZ,
    realtime=True,
    trajectory={"frequency_hz": 0.5},
)


def samples(service: Service, run_id: int) -> dict[str, Any]:
    return dict(service.client.get(f"/api/runs/{run_id}/samples").json())


def test_disabling_admittance_live_makes_admit_ref_equal_ref(service: Service) -> None:
    run = service.start_run(**LIVE, duration_s=6.0)
    service.wait_steps(run["id"], int(1.6 * RATE_HZ))
    body = {
        "mass_kg": 10.0,
        "damping_n_s_per_m": 140.0,
        "stiffness_n_per_m": 1000.0,
        "force_setpoint_n": 0.0,
        "enabled": False,
        "ramp_s": 0.0,
    }
    response = service.client.put(f"/api/runs/{run['id']}/admittance", json=body)
    assert response.status_code == 200, response.text
    ended = service.wait_run(run["id"])
    assert ended["status"] == "completed"
    (event,) = service.events(run["id"], "gains")
    assert event["data"]["enabled"] is False and event["t_s"] > 1.0
    s = samples(service, run["id"])
    t = np.array(s["t_s"])
    admit_ref = np.array(s["admit_ref_m"])
    gap = np.abs(admit_ref - np.array(s["ref_m"])).max(axis=1)
    assert gap[t < event["t_s"]].max() > 1e-4  # the admittance was yielding before ...
    # ... fades out over the run's gain ramp (1 s) whatever ramp_s the gains asked for ...
    assert gap[t >= event["t_s"] + ended["config"]["admittance"]["ramp_s"]].max() == 0.0
    # ... and x_r never stepped: no move beyond the wave's own per-step travel and a share.
    own = np.pi * LIVE["trajectory"]["frequency_hz"] * 20.8e-3 / RATE_HZ
    assert np.abs(np.diff(admit_ref, axis=0)).max() <= 1.5 * own


def test_stiffer_gains_shrink_the_retreat(service: Service) -> None:
    run = service.start_run(**LIVE, duration_s=6.0)
    service.wait_steps(run["id"], int(1.2 * RATE_HZ))
    body = {
        "mass_kg": 10.0,
        "damping_n_s_per_m": 400.0,
        "stiffness_n_per_m": 20000.0,
        "ramp_s": 0.2,
    }
    assert service.client.put(f"/api/runs/{run['id']}/admittance", json=body).status_code == 200
    service.wait_run(run["id"])
    (event,) = service.events(run["id"], "gains")
    s = samples(service, run["id"])
    t = np.array(s["t_s"])
    retreat = (np.array(s["ref_m"]) - np.array(s["admit_ref_m"])).mean(axis=1)
    force = np.array(s["force_n"]).mean(axis=1)
    # Quasi-static retreat (F - F_d)/K_a: per newton it must drop ~20x once the ramp is over.
    before = (t < event["t_s"]) & (force > 0.05)
    after = (t > event["t_s"] + 0.5) & (force > 0.05)
    assert before.any() and after.any()
    assert np.median(retreat[after] / force[after]) < 0.25 * np.median(
        retreat[before] / force[before]
    )


def test_mode_change_switches_the_reference_live(service: Service) -> None:
    run = service.start_run(**LIVE, duration_s=5.0)
    service.wait_steps(run["id"], int(1.0 * RATE_HZ))
    response = service.client.put(f"/api/runs/{run['id']}/mode", json={"mode": "fasting"})
    assert response.status_code == 200, response.text
    assert response.json()["admittance_enabled"] is False  # the fasting default
    ended = service.wait_run(run["id"])
    (event,) = service.events(run["id"], "mode")
    assert event["data"]["mode"] == "fasting"
    # the run, in the list too, says admittance went off (config says how it started)
    assert ended["config"]["admittance"]["enabled"] and ended["admittance_changes"] == [False]
    listed = service.client.get("/api/runs").json()["data"]
    assert next(r for r in listed if r["id"] == run["id"])["admittance_changes"] == [False]
    s = samples(service, run["id"])
    t = np.array(s["t_s"])
    after = t >= event["t_s"]
    origin = event["data"]["trajectory_origin_s"]
    x_d, _ = fasting().reference(t[after] - origin)
    ref = np.array(s["ref_m"])
    # stored to the references' grid (backend/storage/layout.py PRECISION)
    np.testing.assert_allclose(ref[after], x_d, rtol=0, atol=PRECISION["ref_m"].tolerance * 1.001)
    # The switch continues the wave where it was: no jump beyond one period's travel.
    k = int(np.argmax(after))
    # the old wave (0.5 Hz, 20.8 mm) is the faster of the two
    max_speed = np.pi * LIVE["trajectory"]["frequency_hz"] * fasting().amplitude_m
    assert np.abs(ref[k] - ref[k - 1]).max() <= 1.5 * max_speed / RATE_HZ
    # Fasting turns admittance off: its offset fades out over the gain ramp, then x_r = x_d.
    faded = t >= event["t_s"] + ended["config"]["admittance"]["ramp_s"]
    np.testing.assert_array_equal(np.array(s["admit_ref_m"])[faded], ref[faded])


def test_stop_and_changes_to_a_run_that_is_not_live(service: Service) -> None:
    run = service.start_run(**LIVE, duration_s=30.0)
    service.wait_steps(run["id"], 10)
    stopped = service.client.post(f"/api/runs/{run['id']}/stop", json={"operator": "Dr Stop"})
    assert stopped.status_code == 200
    assert stopped.json()["status"] == "stopped"  # the answer is the run after the stop
    ended = service.wait_run(run["id"])
    assert ended["status"] == "stopped" and ended["reason"] == "stopped by Dr Stop"
    assert 10 <= ended["n_samples"] < 30 * RATE_HZ
    # an event like the other operator actions: who, and when (run time and wall time)
    (stop,) = service.events(run["id"], "stop")
    assert stop["message"] == "stopped by Dr Stop" and stop["data"] == {"operator": "Dr Stop"}
    # the run's time is step * dt (35 * 0.02 = 0.7000000000000001), the bound n / rate (0.7):
    # a stop at the step after the last stored one is inside it, to a rounding
    assert (10 - 1) / RATE_HZ <= stop["t_s"] <= ended["n_samples"] / RATE_HZ * (1 + 1e-12)
    assert stop["wall_time"] is not None
    assert ended["n_samples"] * 5 == service.stored_samples(run["id"])
    gains = {"mass_kg": 10.0, "damping_n_s_per_m": 140.0, "stiffness_n_per_m": 1000.0}
    for method, path, body in (
        ("post", f"/api/runs/{run['id']}/stop", None),
        ("put", f"/api/runs/{run['id']}/admittance", gains),
        ("put", f"/api/runs/{run['id']}/mode", {"mode": "fasting"}),
    ):
        response = service.client.request(method, path, json=body)
        assert response.status_code == 409, path
        assert "not live" in response.json()["detail"]
    assert service.client.get(f"/api/runs/{run['id']}/metrics").status_code == 200


@pytest.mark.alone  # the vent confirmed within 100 ms: wall time
def test_emergency_stop_aborts_the_live_run(service: Service) -> None:
    run = service.start_run(**LIVE, duration_s=30.0)
    service.wait_steps(run["id"], 10)
    response = service.client.post("/api/estop").json()
    assert response["vent_confirmed"] and not response["worker_killed"]
    assert response["aborted_run_id"] == run["id"] and response["outcome"] == "vented"
    assert response["elapsed_ms"] < 100 and "confirmed" in response["message"]
    ended = service.wait_run(run["id"], timeout_s=5)
    assert ended["status"] == "aborted" and "emergency stop" in ended["reason"]
    (estop,) = service.events(run["id"], "estop", at_least=1)  # recorded once, with what happened
    assert estop["data"]["vent_confirmed"] is True
    # at the run time of the last step before the vent, as the run's other events
    assert (10 - 1) / RATE_HZ <= estop["t_s"] <= ended["n_samples"] / RATE_HZ
    # idle on the simulated rig: no rig is open, the worker says so, nothing vented, no run
    idle = service.client.post("/api/estop").json()
    assert idle["aborted_run_id"] is None and idle["outcome"] == "no_rig"
    assert idle["vent_confirmed"] is False and not idle["worker_killed"]
    deadline = time.monotonic() + 5
    newest = estop
    while newest["id"] == estop["id"] and time.monotonic() < deadline:
        time.sleep(0.05)
        newest = service.client.get("/api/events", params={"kind": "estop"}).json()[0]
    assert newest["run_id"] is None and newest["t_s"] is None  # no run: no run time
    # a page opened later finds the alarm among the events of every run
    found = service.client.get("/api/events", params={"kind": ["estop", "safety"]}).json()
    assert any(e["run_id"] == run["id"] and e["kind"] == "estop" for e in found)
    assert all(e["kind"] in ("estop", "safety") for e in found)
    assert [e["id"] for e in found] == sorted((e["id"] for e in found), reverse=True)
    later = service.client.get(
        "/api/events", params={"kind": "estop", "since": "2999-01-01T00:00:00Z"}
    ).json()
    assert later == []
    assert service.client.get("/api/events", params={"since": "soon"}).status_code == 422


def test_two_concurrent_starts_give_one_run_and_one_409(service: Service) -> None:
    before = service.count("run")
    barrier = threading.Barrier(2)
    codes: list[int] = []

    def start() -> None:
        barrier.wait()
        codes.append(service.client.post("/api/runs", json={**LIVE, "duration_s": 1.0}).status_code)

    threads = [threading.Thread(target=start) for _ in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert sorted(codes) == [201, 409]
    assert service.count("run") == before + 1
    live = service.client.get("/api/status").json()["live_run_id"]
    if live is not None:
        service.wait_run(live)


@pytest.mark.parametrize("path", ["/api/runs/{id}/admittance"])
def test_invalid_live_gains_are_refused_and_not_recorded(service: Service, path: str) -> None:
    run = service.start_run(**LIVE, duration_s=20.0)
    url = path.format(id=run["id"])
    bad = [
        ({"mass_kg": 0.0, "damping_n_s_per_m": 1.0, "stiffness_n_per_m": 1.0}, "mass_kg"),
        (
            {"mass_kg": 1.0, "damping_n_s_per_m": -1.0, "stiffness_n_per_m": 1.0},
            "damping_n_s_per_m",
        ),
        ({"mass_kg": 0.001, "damping_n_s_per_m": 1.0, "stiffness_n_per_m": 1e6}, "Nyquist"),
    ]
    for body, named in bad:
        response = service.client.put(url, json=body)
        assert response.status_code == 422, body
        assert named in response.text
    assert service.client.post(f"/api/runs/{run['id']}/stop").status_code == 200
    assert service.wait_run(run["id"])["status"] == "stopped"  # it was live all along
    assert service.events(run["id"], "gains") == []
