"""Replay through the real server and worker: a real-time run with live gain changes, an
admittance toggle and a mode switch, replayed on the simulated rig, gives the same samples bit
for bit (read from the database file, every step and signal), the same live changes at the
same steps, the same end (a stop or an e-stop at the same step), and a new run linked to its
source."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import pytest
from stored import assert_same_samples

if TYPE_CHECKING:
    from harness import Service

RATE_HZ = 50.0
LIVE = dict(
    object="gelatin-round",
    mode="custom",
    rate_hz=RATE_HZ,
    realtime=True,
    seed=7,
    trajectory={"frequency_hz": 0.5},
    simulation={"options": {"force_noise_n": 0.01, "delay_steps": 1}},
)
GAINS_A = {"mass_kg": 10.0, "damping_n_s_per_m": 300.0, "stiffness_n_per_m": 5000.0, "ramp_s": 0.2}
GAINS_B = {"mass_kg": 8.0, "damping_n_s_per_m": 200.0, "stiffness_n_per_m": 2000.0}


def changes(service: Service, run_id: int) -> list[tuple[str, Any]]:
    found = service.client.get(f"/api/runs/{run_id}/events").json()
    keep = ("gains", "mode")
    return [(e["kind"], e["data"]) for e in found if e["kind"] in keep]


def wait_until(service: Service, run_id: int, t_s: float) -> None:
    service.wait_steps(run_id, int(t_s * RATE_HZ))


def replay(service: Service, run_id: int, **body: Any) -> dict[str, Any]:
    response = service.client.post(f"/api/runs/{run_id}/replay", json=body)
    assert response.status_code == 201, response.text
    return service.wait_run(response.json()["id"])


def test_a_realtime_run_with_live_changes_replays_bit_for_bit(service: Service) -> None:
    run = service.start_run(**LIVE, duration_s=6.0, name="live changes")
    run_id = run["id"]
    wait_until(service, run_id, 1.0)
    put = service.client.put
    assert put(f"/api/runs/{run_id}/admittance", json=GAINS_A).status_code == 200
    wait_until(service, run_id, 2.0)
    assert put(f"/api/runs/{run_id}/mode", json={"mode": "postprandial"}).status_code == 200
    wait_until(service, run_id, 3.0)
    body = {**GAINS_B, "enabled": False}
    assert put(f"/api/runs/{run_id}/admittance", json=body).status_code == 200
    wait_until(service, run_id, 4.0)
    assert put(f"/api/runs/{run_id}/admittance", json={"enabled": True}).status_code == 200
    source = service.wait_run(run_id)
    assert source["status"] == "completed"
    timeline = changes(service, run_id)
    assert [kind for kind, _ in timeline] == ["gains", "mode", "gains", "gains"]

    again = replay(service, run_id)
    assert again["status"] == "completed", again["reason"]
    assert again["source_run_id"] == run_id
    assert again["config"]["rig"] == "sim" and again["config"]["realtime"] is False
    assert again["name"] == f"replay of run {run_id} (live changes)"
    # The same changes at the same control steps, with the same resulting state ...
    assert changes(service, again["id"]) == timeline
    # ... and the same samples, every step and signal, bit for bit.
    assert_same_samples(service.db_path, run_id, again["id"])
    diff = service.client.get(f"/api/runs/{again['id']}/difference").json()
    assert diff["identical"] is True and diff["steps_compared"] == 6 * int(RATE_HZ)
    assert set(diff["max_abs_difference"].values()) == {0.0}


def test_a_run_stopped_early_replays_its_steps_and_its_stop(service: Service) -> None:
    run = service.start_run(**LIVE, duration_s=30.0)
    wait_until(service, run["id"], 1.5)
    service.client.post(f"/api/runs/{run['id']}/stop")
    source = service.wait_run(run["id"])
    assert source["status"] == "stopped"
    again = replay(service, run["id"], name="stopped one", realtime=True)
    assert again["status"] == "stopped" and again["name"] == "stopped one"
    assert again["reason"].startswith(f"replays run {run['id']}'s stop at step ")
    assert again["n_samples"] == source["n_samples"]
    assert again["config"]["realtime"] is True
    (stop,) = service.events(again["id"], "stop", 1)
    assert stop["data"]["step"] == source["n_samples"]
    assert_same_samples(service.db_path, run["id"], again["id"])


def test_an_estopped_run_replays_to_its_estop_at_the_same_step(service: Service) -> None:
    """Found by a user's trial (issue 20): the replay of an e-stopped run ran its steps and
    ended `completed`, with no `estop` event."""
    run = service.start_run(**LIVE, duration_s=30.0)
    wait_until(service, run["id"], 1.5)
    assert service.client.post("/api/estop").json()["aborted_run_id"] == run["id"]
    source = service.wait_run(run["id"])
    assert source["status"] == "aborted"
    (source_estop,) = service.events(run["id"], "estop", 1)

    again = replay(service, run["id"])
    steps = source["n_samples"]
    assert again["status"] == "aborted", again["reason"]
    assert again["reason"].startswith(f"replays run {run['id']}'s emergency stop at step {steps}")
    assert again["n_samples"] == steps
    (estop,) = service.events(again["id"], "estop", 1)
    assert estop["data"] == {
        "replays_run_id": run["id"],
        "source_event_id": source_estop["id"],
        "step": steps,
    }
    assert estop["t_s"] == pytest.approx(steps / RATE_HZ) and estop["message"] == again["reason"]
    assert_same_samples(service.db_path, run["id"], again["id"])
    # The simulated rig has no port: its rig info said the object's name in that field.
    (start,) = service.events(again["id"], "start", 1)
    assert start["data"]["rig"]["kind"] == "simulated" and start["data"]["rig"]["port"] is None


def test_a_different_run_is_not_identical(service: Service) -> None:
    one = service.wait_run(service.start_run(**{**LIVE, "realtime": False}, duration_s=2.0)["id"])
    two = service.wait_run(
        service.start_run(**{**LIVE, "realtime": False, "seed": 8}, duration_s=2.0)["id"]
    )
    diff = service.client.get(f"/api/runs/{two['id']}/difference?against={one['id']}").json()
    assert diff["identical"] is False and diff["first_different_step"] is not None
    assert 0 < diff["max_abs_difference"]["force_n"] < 1.0  # newtons: a noise-sized difference
    assert diff["max_abs_difference"]["t_s"] == 0.0


@pytest.mark.parametrize(
    ("path", "code", "says"),
    [
        ("/api/runs/999999/replay", 404, "not found"),
        ("/api/runs/0/replay", 422, "run_id"),
    ],
)
def test_replay_of_what_is_not_there(service: Service, path: str, code: int, says: str) -> None:
    response = service.client.post(path, json={})
    assert response.status_code == code, response.text
    assert says in response.text


def test_replay_refusals_say_why(service: Service) -> None:
    live = service.start_run(**LIVE, duration_s=20.0)
    try:
        response = service.client.post(f"/api/runs/{live['id']}/replay")
        assert response.status_code == 409 and "once it has ended" in response.text
    finally:
        service.client.post(f"/api/runs/{live['id']}/stop")
        service.wait_run(live["id"])
    plain = service.wait_run(service.start_run(**{**LIVE, "realtime": False}, duration_s=1.0)["id"])
    response = service.client.get(f"/api/runs/{plain['id']}/difference")
    assert response.status_code == 409 and "?against=" in response.text
    response = service.client.post(f"/api/runs/{plain['id']}/replay", json={"colour": "red"})
    assert response.status_code == 422 and "colour" in response.text


def test_the_replay_command_replays_through_the_service(service: Service) -> None:
    import subprocess
    import sys

    source = service.wait_run(
        service.start_run(**{**LIVE, "realtime": False}, duration_s=2.0)["id"]
    )
    cmd = [
        sys.executable,
        "-m",
        "backend.cli.main",
        "replay",
        str(source["id"]),
        "--url",
        service.url,
    ]
    done = subprocess.run([*cmd, "--check"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert f"replays run {source['id']}" in done.stdout
    assert "identical to run" in done.stdout and "bit for bit" in done.stdout
    missing = subprocess.run(
        [*cmd[:-3], "999999", "--url", service.url], capture_output=True, text=True, timeout=60
    )
    assert missing.returncode == 2 and "run 999999 not found" in missing.stderr
    # an e-stopped run's replay ends aborted at the same step, as its source did: exit 0
    estopped = service.start_run(**LIVE, duration_s=30.0)
    wait_until(service, estopped["id"], 0.5)
    service.client.post("/api/estop")
    steps = service.wait_run(estopped["id"])["n_samples"]
    service.events(estopped["id"], "estop", 1)
    cmd[-3] = str(estopped["id"])
    done = subprocess.run([*cmd, "--check"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"aborted after {steps} steps, as run {estopped['id']} did" in done.stdout
    assert f"replays run {estopped['id']}'s emergency stop at step {steps}" in done.stdout
    nobody = subprocess.run(
        [*cmd[:-2], "--url", "http://127.0.0.1:9"], capture_output=True, text=True, timeout=60
    )
    assert nobody.returncode == 2 and "no Antrum service answers" in nobody.stderr
