"""The replay plan read from a stored run: its live changes at their steps, its configuration,
and how it ends (as its source did)."""

from __future__ import annotations

import pytest

from backend.db.models import Event, Run
from backend.runconfig.model import RunConfig
from backend.runs.replay import ReplayRefusedError, replay_config, replay_ending, timeline_of

RATE_HZ = 18.0
GAINS = {"mass_kg": 9.0, "damping_n_s_per_m": 100.0, "stiffness_n_per_m": 500.0}
GAINS_DATA = {**GAINS, "force_setpoint_n": 0.1, "ramp_s": None, "enabled": True}
MODE_DATA = {"mode": "fasting", "trajectory": {"frequency_hz": 0.05}, "admittance_enabled": False}


def event(id_: int, kind: str, t_s: float | None, data: dict | None, message: str = "") -> Event:
    return Event(id=id_, run_id=1, kind=kind, message=message, t_s=t_s, data=data)


def test_changes_come_at_their_stored_step_in_stored_order() -> None:
    events = [
        event(1, "check", 0.0, {"stable": True}),
        event(2, "gains", 10 / RATE_HZ, {**GAINS_DATA, "step": 10}),
        event(3, "mode", 20 / RATE_HZ, {**MODE_DATA, "step": 20}),
        event(4, "gains", 20 / RATE_HZ, {**GAINS_DATA, "enabled": False, "step": 20}),
        event(5, "error", 30 / RATE_HZ, None),
    ]
    timeline = timeline_of(events, RATE_HZ, steps=100)
    assert [c.step for c in timeline] == [10, 20, 20]
    assert timeline[0].gains == {**GAINS, "force_setpoint_n": 0.1}
    assert timeline[0].ramp_s is None and timeline[0].enabled is True
    assert timeline[1].mode == "fasting" and timeline[1].admittance_enabled is False
    assert timeline[2].enabled is False


def test_events_stored_before_the_step_was_use_their_time() -> None:
    # t_s = step · dt exactly; a step that is not exact in binary still rounds back.
    for step in (1, 7, 123, 45_678):
        (change,) = timeline_of(
            [event(1, "gains", step * (1 / RATE_HZ), GAINS_DATA)], RATE_HZ, 10**6
        )
        assert change.step == step


def test_changes_after_the_last_step_are_left_out() -> None:
    events = [event(1, "gains", 50 / RATE_HZ, {**GAINS_DATA, "step": 50})]
    assert timeline_of(events, RATE_HZ, steps=50) == ()
    assert len(timeline_of(events, RATE_HZ, steps=51)) == 1


def test_an_event_without_its_data_is_refused_with_its_id() -> None:
    with pytest.raises(ReplayRefusedError, match=r"event 7 .*mode"):
        timeline_of([event(7, "mode", 1.0, {"mode": "fasting"})], RATE_HZ, 100)


def test_the_replay_config_is_the_source_on_the_simulated_rig_for_its_steps() -> None:
    source = RunConfig(rig="serial", realtime=True, duration_s=60.0, rate_hz=RATE_HZ)
    again = replay_config(source, steps=457)
    assert again.rig == "sim" and again.realtime is False and again.n_steps == 457
    assert (
        again.model_copy(update={"rig": "serial", "realtime": True, "duration_s": 60.0}) == source
    )


def ended_run(status: str, reason: str) -> Run:
    return Run(id=5, name="", status=status, reason=reason, object="gelatin-round", mode="custom")


def test_a_completed_run_replays_to_its_completion() -> None:
    assert replay_ending(ended_run("completed", ""), [], steps=339) is None


def test_an_estopped_run_replays_to_its_estop_at_its_step() -> None:
    vented = "emergency stop: rig vented: the worker confirmed in 2.0 ms"
    events = [event(1, "start", 0.0, {}), event(2, "estop", 6.7, {"outcome": "vented"}, vented)]
    ending = replay_ending(ended_run("aborted", "emergency stop by the operator"), events, 339)
    assert ending is not None
    assert (ending.status, ending.event_kind) == ("aborted", "estop")
    assert ending.reason == (
        "replays run 5's emergency stop at step 339: "
        "emergency stop: rig vented: the worker confirmed in 2.0 ms"
    )
    assert ending.event_data == {"replays_run_id": 5, "source_event_id": 2}


def test_a_stopped_run_replays_to_its_stop_and_an_interrupted_one_says_its_end() -> None:
    stop = event(3, "stop", 1.0, {"operator": "ana"}, "stopped by ana")
    ending = replay_ending(ended_run("stopped", "stopped by ana"), [stop], 50)
    assert ending is not None and (ending.status, ending.event_kind) == ("stopped", "stop")
    assert ending.reason == "replays run 5's stop at step 50: stopped by ana"
    cut = replay_ending(ended_run("interrupted", "the server stopped"), [], 50)
    assert cut is not None and (cut.status, cut.event_kind) == ("interrupted", None)
    assert cut.reason == "replays run 5's end (interrupted) at step 50: the server stopped"
