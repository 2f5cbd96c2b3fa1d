"""Suspensions through the real server and worker on the simulated rig's scheduled faults: a
2 s link loss that suspends (vented), resumes at the start of the cycle and completes with the
held span in its events; a fault that outlasts max_hold_s aborts with the reason; a faulty
sensor and a lost supply held safe and resumed; an operator's pause; and a replay of a
suspended run equal to it bit for bit."""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy import create_engine
from sqlmodel import Session
from stored import assert_same_samples, read_samples

from backend.runs.replay import plan_replay
from backend.storage import run_samples
from backend.storage.layout import PRECISION
from backend.twin.process.simulate import simulate_run

if TYPE_CHECKING:
    from harness import Service

RATE_HZ = 25.0
WAVE = {"mode": "custom", "rate_hz": RATE_HZ, "trajectory": {"frequency_hz": 0.2}}


def faulty(kind: str, at_s: float, duration_s: float, **more: Any) -> dict[str, Any]:
    return {"faults": [{"kind": kind, "at_s": at_s, "duration_s": duration_s, **more}]}


def test_a_link_loss_suspends_resumes_at_the_cycle_and_completes(service: Service) -> None:
    run = service.start_run(
        **WAVE, duration_s=12.0, realtime=False, simulation=faulty("link_lost", 6.5, 2.0)
    )
    ended = service.wait_run(run["id"])
    assert ended["status"] == "completed", ended["reason"]
    (suspend,) = service.events(run["id"], "suspend", at_least=1)
    (resume,) = service.events(run["id"], "resume", at_least=1)
    assert suspend["data"]["condition"] == "link_lost" and suspend["data"]["vent"]
    at = suspend["data"]["step"]
    assert at == math.ceil(6.5 * RATE_HZ)  # the first read on the rig's clock past 6.5 s
    # held 2 s of link loss, then resume_after_s = 2 s of a link that answers
    assert abs(resume["data"]["held_s"] - 4.0) <= 2 / RATE_HZ
    steps, _t, fields = read_samples(service.db_path, run["id"])
    # the run still ran its 12 s of wave: lengthened by the part of the cycle played again
    # (the suspension came 1.52 s into the cycle that began at 5 s)
    assert resume["data"]["extended_steps"] == round((at / RATE_HZ - 5.0) * RATE_HZ)
    assert steps.size == round(12.0 * RATE_HZ) + resume["data"]["extended_steps"]
    ref, disp = fields["ref_m"], fields["disp_m"]
    own = np.pi * 0.2 * 20.8e-3 / RATE_HZ
    # under control the reference never steps: before the loss, and after the resume, which
    # fades it in from where the vented rig relaxed to (its first step is at most one of the
    # wave's own away from the rig) at the start of the cycle
    before, after = steps < at, steps >= resume["data"]["step"]
    assert np.abs(np.diff(ref[before], axis=0)).max() <= 1.5 * own
    assert np.abs(np.diff(ref[after], axis=0)).max() <= 1.5 * own
    assert np.abs(ref[after][0] - disp[after][0]).max() <= 1.5 * own
    assert disp[after][0].max() < 1e-3  # the vented ring had relaxed

    again = service.client.post(f"/api/runs/{run['id']}/replay", json={})
    assert again.status_code == 201, again.text
    replayed = service.wait_run(again.json()["id"])
    assert replayed["status"] == "completed", replayed["reason"]
    assert_same_samples(service.db_path, run["id"], replayed["id"])


def test_a_fault_past_max_hold_s_aborts_the_run_with_the_reason(service: Service) -> None:
    run = service.start_run(
        **WAVE, duration_s=20.0, realtime=False,
        simulation=faulty("link_lost", 3.0, 60.0), suspension={"max_hold_s": 4.0},
    )  # fmt: skip
    ended = service.wait_run(run["id"])
    assert ended["status"] == "aborted"
    assert "longer than max_hold_s = 4 s" in ended["reason"] and "link was lost" in ended["reason"]
    # its replay and its twin end where it did, though no resume ends their hold
    again = service.client.post(f"/api/runs/{run['id']}/replay", json={})
    assert again.status_code == 201, again.text
    replayed = service.wait_run(again.json()["id"])
    assert replayed["status"] == "aborted" and "held past max_hold_s" in replayed["reason"]
    assert service.stored_samples(replayed["id"]) == service.stored_samples(run["id"])
    twin = service.client.get(f"/api/runs/{run['id']}/twin", timeout=60)
    assert twin.status_code == 200, twin.text
    assert twin.json()["n_steps"] == service.stored_samples(run["id"]) // 5


def test_a_faulty_sensor_and_a_lost_supply_are_held_safe_and_resumed(service: Service) -> None:
    run = service.start_run(
        **WAVE,
        duration_s=10.0,
        realtime=False,
        simulation=faulty("sensor_fault", 4.0, 1.0, bellow=2),
    )
    ended = service.wait_run(run["id"])
    assert ended["status"] == "completed", ended["reason"]
    (suspend,) = service.events(run["id"], "suspend", at_least=1)
    (resume,) = service.events(run["id"], "resume", at_least=1)
    assert suspend["data"]["condition"] == "sensor_fault"
    assert "force_n must be finite" in suspend["message"] and "(bellow 2)" in suspend["message"]
    # no step while the sensor reads NaN (1 s), then resume_after_s (2 s) of good readings
    assert resume["data"]["held_steps"] == 0 and abs(resume["data"]["held_s"] - 3.0) <= 0.1
    _, _, fields = read_samples(service.db_path, run["id"])
    assert np.isfinite(fields["force_n"]).all()

    supply = service.start_run(
        **WAVE, duration_s=12.0, realtime=False, object="none",
        simulation=faulty("supply_lost", 3.0, 4.0), suspension={"pressure_error_s": 1.0},
    )  # fmt: skip
    ended = service.wait_run(supply["id"])
    assert ended["status"] == "completed", ended["reason"]
    conditions = [e["data"]["condition"] for e in service.events(supply["id"], "suspend", 1)]
    assert conditions and set(conditions) == {"pressure_following"}
    held = service.events(supply["id"], "resume", 1)
    assert len(held) == len(conditions)  # every hold resumed


def test_an_operator_pauses_and_resumes_a_run(service: Service) -> None:
    run = service.start_run(**WAVE, duration_s=8.0, realtime=True)
    service.wait_steps(run["id"], 2 * round(RATE_HZ))
    paused = service.client.post(f"/api/runs/{run['id']}/pause", json={"operator": "ana"})
    assert paused.status_code == 200, paused.text
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        held = service.get("/api/status")["loop"].get("suspension")
        if held:
            break
        time.sleep(0.05)
    assert held["condition"] == "paused" and held["why"] == "paused by ana"
    time.sleep(1.0)
    assert service.client.post(f"/api/runs/{run['id']}/resume", json={}).status_code == 200
    ended = service.wait_run(run["id"], timeout_s=30)
    assert ended["status"] == "completed"
    (resume,) = service.events(run["id"], "resume", at_least=1)
    assert resume["data"]["condition"] == "paused" and resume["data"]["held_s"] >= 1.0
    steps, _, fields = read_samples(service.db_path, run["id"])
    during = (steps >= service.events(run["id"], "suspend")[0]["data"]["step"]) & (
        steps < resume["data"]["step"]
    )
    assert during.sum() >= RATE_HZ  # held samples stored
    # relaxing towards rest while paused (at RELAX_SPEED_M_S: 20 mm take some 20 s), never up
    held_ref = fields["ref_m"][during][:, 0]
    assert np.all(np.diff(held_ref) <= 1e-12) and held_ref[-1] < held_ref[0]
    # the run's metrics leave the held span out and say how long it was
    metrics = service.get(f"/api/runs/{run['id']}/metrics")
    assert metrics["held_s"] == resume["data"]["held_s"]
    assert metrics["held_spans_steps"] == [[int(steps[during][0]), resume["data"]["step"]]]
    assert metrics["mean_force_n"] is not None
    alarms = service.get("/api/alarms")
    assert any(a["kind"] == "suspend" and a["run_id"] == run["id"] for a in alarms["data"])


def test_the_twin_plays_a_protocol_run_with_its_continue_and_its_suspensions(
    service: Service,
) -> None:
    """simulate_run (the twin's loop) on a stored protocol run's replay plan gives its stored
    samples back (to the storage grid): the continue, a link loss and a pause at their steps."""
    protocol = {"name": "twin", "steps": [
        {"kind": "wave", "name": "a", "duration_s": 3.0, "frequency_hz": 0.5},
        {"kind": "hold", "name": "load", "until_continue": True, "timeout_s": 30.0,
         "expected_s": 1.0},
        {"kind": "wave", "name": "b", "duration_s": 6.0, "frequency_hz": 0.5},
    ]}  # fmt: skip
    run = service.start_run(
        protocol=protocol, rate_hz=RATE_HZ, realtime=True,
        simulation=faulty("link_lost", 1.0, 0.5), suspension={"resume_after_s": 0.2},
    )  # fmt: skip
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        step = service.get("/api/status")["loop"].get("protocol") or {}
        if step.get("waiting"):
            break
        time.sleep(0.05)
    assert service.client.post(f"/api/runs/{run['id']}/continue", json={}).status_code == 200
    time.sleep(1.0)
    assert service.client.post(f"/api/runs/{run['id']}/pause", json={}).status_code == 200
    time.sleep(0.6)
    assert service.client.post(f"/api/runs/{run['id']}/resume", json={}).status_code == 200
    ended = service.wait_run(run["id"], timeout_s=40)
    assert ended["status"] == "completed", ended["reason"]
    engine = create_engine(f"sqlite:///file:{service.db_path}?mode=ro&uri=true")
    with Session(engine) as session:
        plan = plan_replay(session, run["id"])
        _, _, samples = run_samples.read_samples(session.connection(), run_id=run["id"])
    engine.dispose()
    kinds = sorted(
        {(c.suspend is not None, c.unsuspend is not None, c.resume) for c in plan.timeline}
    )
    assert len(plan.timeline) == 5 and len(kinds) == 3  # 2 suspends, 2 resumes, a continue
    again = simulate_run(plan.config, plan.timeline)
    for name in ("disp_m", "force_n", "ref_m", "pressure_cmd_pa"):
        tolerance = PRECISION[name].tolerance * 1.001
        np.testing.assert_allclose(again[name], samples[name], rtol=0, atol=tolerance)
