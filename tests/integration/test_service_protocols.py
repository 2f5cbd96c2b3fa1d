"""Protocol runs through the real server and worker: steps taken at their control steps and
stored as `step` events, a hold that waits until the operator continues it through the API
(who and when stored), a vented hold that commands nothing, per-step metrics, a replay bit for
bit, saved protocols with versions, and refusals that name the step and field."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest
from stored import assert_same_samples, read_samples

if TYPE_CHECKING:
    from harness import Service

RATE_HZ = 25.0
MEAL = {
    "name": "short meal",
    "notes": "a fasting-to-fed transition in seconds",
    "steps": [
        {"kind": "wave", "name": "phase III", "duration_s": 4.0, "frequency_hz": 0.5,
         "admittance": False},
        {"kind": "hold", "name": "load the meal", "until_continue": True, "timeout_s": 60.0,
         "expected_s": 2.0, "vent": True, "note": "load it, then continue"},
        {"kind": "wave", "name": "fed", "duration_s": 4.0, "amplitude_m": 0.0177,
         "end_amplitude_m": 0.0122, "frequency_hz": 0.5, "admittance": True},
        {"kind": "hold", "name": "rest", "duration_s": 1.0},
    ],
}  # fmt: skip


def wait_waiting(service: Service, run_id: int, timeout_s: float = 30.0) -> dict[str, Any]:
    """The worker's protocol status once it says the run waits for the operator."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        loop = service.get("/api/status")["loop"]
        step = loop.get("protocol") if loop.get("run_id") == run_id else None
        if step and step["waiting"]:
            return dict(step)
        time.sleep(0.05)
    raise AssertionError(f"run {run_id} never waited for the operator")


def test_a_hold_waits_for_the_operators_continue_and_the_fed_waves_follow(
    service: Service,
) -> None:
    run = service.start_run(protocol=MEAL, rate_hz=RATE_HZ, realtime=True, seed=3)
    run_id = run["id"]
    assert run["mode"] == "protocol"
    early = service.client.post(f"/api/runs/{run_id}/continue", json={"operator": "ana"})
    assert early.status_code == 409, early.text  # phase III is not a hold
    step = wait_waiting(service, run_id)
    assert (step["index"], step["step_name"], step["left_s"]) == (1, "load the meal", None)
    time.sleep(0.5)  # the operator loads the meal
    answer = service.client.post(f"/api/runs/{run_id}/continue", json={"operator": "ana"})
    assert answer.status_code == 200, answer.text
    ended = service.wait_run(run_id)
    assert ended["status"] == "completed", ended["reason"]

    steps = service.events(run_id, "step", at_least=4)
    assert [e["data"]["name"] for e in steps] == ["phase III", "load the meal", "fed", "rest"]
    at = [e["data"]["step"] for e in steps]
    assert at[0] == 0 and at[1] == round(4.0 * RATE_HZ)
    (cont,) = service.events(run_id, "continue", at_least=1)
    assert cont["data"]["operator"] == "ana" and cont["data"]["step"] == at[2]
    assert cont["data"]["waited_s"] >= 0.5
    assert at[3] - at[2] == round(4.0 * RATE_HZ)

    index, _, fields = read_samples(service.db_path, run_id)
    assert index.size == at[3] + round(1.0 * RATE_HZ)  # the run ended with its last step
    held = slice(at[1], at[2])
    # vented: no command at all while the meal is loaded, and the reference blends to rest
    assert np.all(fields["pressure_cmd_pa"][held] == 0.0)
    assert np.abs(fields["ref_m"][at[2] - 1]).max() < 1e-6
    fed = fields["ref_m"][at[2] : at[3]]
    assert fed.max() > 8e-3  # the fed waves follow the continue
    # the reference never steps: at most 1.5 times the fastest wave's own step per period
    own = np.pi * 0.5 * 20.8e-3 / RATE_HZ
    assert np.abs(np.diff(fields["ref_m"], axis=0)).max() <= 1.5 * own

    table = service.client.get(f"/api/runs/{run_id}/metrics", params={"by": "step"}).json()
    assert [row["name"] for row in table["steps"]] == ["phase III", "load the meal", "fed", "rest"]
    assert "mean_force_n" in table["steps"][0]["metrics"]
    assert table["steps"][0]["start_s"] == 0.0 and table["steps"][2]["start_s"] == at[2] * (
        1 / RATE_HZ
    )

    again = service.client.post(f"/api/runs/{run_id}/replay", json={})
    assert again.status_code == 201, again.text
    replayed = service.wait_run(again.json()["id"])
    assert replayed["status"] == "completed", replayed["reason"]
    assert_same_samples(service.db_path, run_id, replayed["id"])
    replay_steps = service.events(replayed["id"], "step", at_least=4)
    assert [e["data"]["step"] for e in replay_steps] == at


def test_a_hold_nobody_continues_ends_the_run_at_its_timeout(service: Service) -> None:
    protocol = {
        "name": "forgotten",
        "steps": [
            {"kind": "wave", "name": "waves", "duration_s": 2.0, "frequency_hz": 0.5},
            {"kind": "hold", "name": "sample", "until_continue": True, "timeout_s": 3.0,
             "expected_s": 1.0},
            {"kind": "wave", "name": "never", "duration_s": 2.0},
        ],
    }  # fmt: skip
    run = service.start_run(protocol=protocol, rate_hz=RATE_HZ, realtime=False)
    ended = service.wait_run(run["id"])
    assert ended["status"] == "stopped"
    assert "no operator continued the hold 'sample'" in ended["reason"]
    assert service.stored_samples(run["id"]) == 5 * round(5.0 * RATE_HZ)


def test_saved_protocols_have_versions_and_runs_copy_their_steps(service: Service) -> None:
    first = service.post("/api/protocols", MEAL)
    assert first.status_code == 201, first.text
    second = service.post("/api/protocols", {**MEAL, "notes": "second take"})
    assert (first.json()["version"], second.json()["version"]) == (1, 2)
    listed = service.get("/api/protocols")
    assert "mmc-demo" in [p["name"] for p in listed["presets"]]
    saved = [p for p in listed["saved"] if p["name"] == "short meal"]
    assert [p["version"] for p in saved] == [2, 1]
    assert saved[0]["waits_for_operator"] and saved[0]["expected_s"] == 11.0

    run = service.start_run(protocol=first.json()["id"], rate_hz=RATE_HZ, realtime=False)
    deleted = service.client.delete(f"/api/protocols/{first.json()['id']}")
    assert deleted.status_code == 204
    service.stop_live()
    config = service.wait_run(run["id"])["config"]["protocol"]
    assert (config["protocol_id"], config["version"], config["name"]) == (
        first.json()["id"], 1, "short meal",
    )  # fmt: skip
    assert len(config["steps"]) == 4

    # a protocol's own suspension policy is stored with it and goes into the runs made of it
    policy = {"max_hold_s": 1800.0, "resume_after_s": 10.0}
    held = service.post("/api/protocols", {**MEAL, "name": "long holds", "suspension": policy})
    assert held.status_code == 201 and held.json()["suspension"] == policy, held.text
    assert service.get(f"/api/protocols/{held.json()['id']}")["suspension"] == policy
    wrong = service.post("/api/protocols", {**MEAL, "suspension": {"max_hold": 1}})
    assert wrong.status_code == 422, wrong.text
    (refusal,) = wrong.json()["detail"]
    assert refusal["loc"] == ["body", "suspension", "max_hold"], refusal
    assert refusal["msg"] == "Extra inputs are not permitted"
    run = service.start_run(protocol=held.json()["id"], rate_hz=RATE_HZ, realtime=False,
                            suspension={"resume_after_s": 3.0})  # fmt: skip
    service.stop_live()
    config = service.wait_run(run["id"])["config"]
    assert config["suspension"]["max_hold_s"] == 1800.0  # the protocol's
    assert config["suspension"]["resume_after_s"] == 3.0  # the run's own, over it

    preview = service.get("/api/protocols/preview", protocol="mmc-demo", points=500)
    assert len(preview["t_s"]) <= 500 and preview["compressed"] is True
    assert [s["name"] for s in preview["steps"]] == ["phase I", "phase II", "phase III"]


def test_a_protocol_that_cannot_run_is_refused_naming_the_step_and_field(
    service: Service,
) -> None:
    def refusal(protocol: Any, **body: Any) -> str:
        response = service.post("/api/runs", {"protocol": protocol, **body})
        assert response.status_code == 422, response.text
        detail = response.json()["detail"]
        said = "; ".join(".".join(map(str, d["loc"])) + ": " + d["msg"] for d in detail)
        return said

    wide = {"name": "w", "steps": [{"kind": "wave", "name": "a", "duration_s": 5,
                                    "amplitude_m": 0.04}]}  # fmt: skip
    assert "body.protocol.steps.0.wave.amplitude_m: must be in (0, 0.0312]" in refusal(wide)
    assert "steps" in refusal({"name": "empty", "steps": []})
    stuck = {"name": "s", "steps": [{"kind": "hold", "name": "forever"}]}
    assert "steps.0.hold.duration_s: must be given" in refusal(stuck)
    stiff = {"name": "k", "steps": [{"kind": "wave", "name": "stiff", "duration_s": 5,
             "gains": {"mass_kg": 0.01, "stiffness_n_per_m": 1e6}}]}  # fmt: skip
    assert "body.protocol.steps.0.gains: admittance ω_a" in refusal(stiff)
    assert "(step 0, 'stiff')" in refusal(stiff)
    assert "no preset" in refusal("mmc-dmeo")
    assert "leave duration_s out" in refusal("mmc-demo", duration_s=10)
    assert "leave mode out" in refusal("mmc-demo", mode="fasting")


def test_one_step_of_two_protocol_runs_is_compared(service: Service) -> None:
    def meal(admittance: bool) -> dict[str, Any]:
        return {
            "name": f"meal {admittance}",
            "steps": [
                {"kind": "hold", "name": "rest", "duration_s": 2.0},
                {"kind": "wave", "name": "fed", "duration_s": 30.0, "frequency_hz": 0.2,
                 "admittance": admittance},
            ],
        }  # fmt: skip

    off = service.start_run(protocol=meal(False), rate_hz=RATE_HZ, realtime=False)
    service.wait_run(off["id"])
    on = service.start_run(protocol=meal(True), rate_hz=RATE_HZ, realtime=False)
    service.wait_run(on["id"])
    table = service.get("/api/compare", a=off["id"], b=on["id"], step=1)
    assert table["step"] == 1 and table["baseline"] == off["id"]
    assert table["metrics"]["mean_force_n"]["change_pct"] < -5  # admittance on yields
    whole = service.get("/api/compare", a=off["id"], b=on["id"])
    assert whole["step"] is None
    assert whole["threshold_window_s"] != table["threshold_window_s"]  # the step's own span
    missing = service.get("/api/compare", a=off["id"], b=on["id"], step=7)
    assert any("ran no step 7" in w for w in missing["warnings"])


def test_a_preview_of_what_no_run_could_play_is_refused(service: Service) -> None:
    days = {"name": "days", "steps": [{"kind": "wave", "name": "w", "duration_s": 3e5}]}
    response = service.post("/api/protocols/preview", days)
    assert response.status_code == 422, response.text
    assert "beyond a run's 6 h" in response.text
    assert service.post("/api/protocols", days).status_code == 422


def test_the_fasting_to_fed_preset_waits_for_the_meal_and_then_feeds(service: Service) -> None:
    """The preset itself, not in real time: phase III (10 min), the vented hold to load the
    meal continued through the API as soon as it waits, then the fed waves; stopped once they
    have run a few periods (the meal's 2 h are not needed to see them)."""
    run = service.start_run(protocol="fasting-to-fed", rate_hz=10.0, realtime=False)
    run_id = run["id"]
    assert run["config"]["protocol"]["preset"] == "fasting-to-fed"
    step = wait_waiting(service, run_id, timeout_s=120)
    assert step["step_name"] == "load the meal" and step["vented"]
    response = service.client.post(f"/api/runs/{run_id}/continue", json={"operator": "bo"})
    assert response.status_code == 200, response.text
    fed = service.events(run_id, "step", at_least=3)[2]
    assert fed["data"]["name"] == "fed 1"
    service.wait_steps(run_id, fed["data"]["step"] + 1200, timeout_s=120)  # 2 min of meal
    service.stop_live()
    service.wait_run(run_id)
    _, _t, fields = read_samples(service.db_path, run_id)
    after = fields["ref_m"][fed["data"]["step"] : fed["data"]["step"] + 1200]
    # the fed waves: 20 s period, the stroke starting at 68 % occlusion (17.7 mm)
    assert after.max() == pytest.approx(0.68 * 26e-3, rel=0.01)
    held = fields["pressure_cmd_pa"][
        service.events(run_id, "step")[1]["data"]["step"] : fed["data"]["step"]
    ]
    assert np.all(held == 0.0)
