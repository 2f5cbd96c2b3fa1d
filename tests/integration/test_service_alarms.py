"""Alarms kept by the server: one incident is one alarm (an e-stop during a run is its `estop`
event, not also the aborted run), a run that ended abnormally without an alarm event is an
alarm of its own, and an acknowledgement (who, when) is stored once and seen by every client,
which the stream tells."""

from __future__ import annotations

import json
from datetime import timedelta
from pathlib import Path
from typing import TYPE_CHECKING

import pytest
from sqlmodel import Session
from stored import migrated_engine
from websockets.sync.client import connect

from backend.db import crud
from backend.db.models import Run, utc_now
from backend.runs import alarms

if TYPE_CHECKING:
    from harness import Service


def test_one_estop_is_one_alarm_and_its_acknowledgement_is_the_servers(service: Service) -> None:
    run = service.start_run(object="gelatin-round", duration_s=30.0, rate_hz=50.0, realtime=True)
    service.wait_steps(run["id"], 10)
    assert service.client.post("/api/estop").json()["vent_confirmed"]
    assert service.wait_run(run["id"])["status"] == "aborted"
    service.events(run["id"], "estop", at_least=1)  # stored after the e-stop answered
    listed = service.client.get("/api/alarms").json()
    mine = [a for a in listed["data"] if a["run_id"] == run["id"]]
    (alarm,) = mine  # the estop event; the run it aborted is not a second alarm
    assert alarm["kind"] == "estop" and alarm["key"].startswith("event:")
    assert alarm["acked_by"] is None and listed["active"] >= 1
    ws_url = service.url.replace("http", "ws") + "/api/stream"
    with connect(ws_url, open_timeout=5) as stream:
        body = {"keys": [alarm["key"]], "operator": "sj"}
        answer = service.client.post("/api/alarms/ack", json=body)
        assert answer.status_code == 200, answer.text
        told = [json.loads(stream.recv(timeout=5)) for _ in range(20)]
        assert any(m.get("type") == "alarms" for m in told)
    again = service.client.post("/api/alarms/ack", json={"keys": [alarm["key"]], "operator": "jb"})
    assert again.status_code == 200
    (stored,) = [a for a in again.json()["data"] if a["key"] == alarm["key"]]
    assert stored["acked_by"] == "sj" and stored["acked_at"] >= alarm["at"]  # the first stays
    later = service.client.get("/api/alarms").json()
    assert [a for a in later["data"] if a["key"] == alarm["key"]] == [stored]


def test_refused_acknowledgements_say_why(service: Service) -> None:
    cases = (
        ({"keys": ["event:999999"], "operator": "sj"}, 404, "no alarm event 999999"),
        ({"keys": ["run:1"], "operator": "  "}, 422, "say who acknowledges"),
        ({"keys": ["bogus"], "operator": "sj"}, 422, "keys"),
        ({"keys": [], "operator": "sj"}, 422, "keys"),
    )
    for body, status, words in cases:
        response = service.client.post("/api/alarms/ack", json=body)
        assert response.status_code == status, (body, response.text)
        assert words in response.text


def test_abnormal_ends_without_an_alarm_event_are_alarms(tmp_path: Path) -> None:
    engine = migrated_engine(tmp_path / "alarms.db")
    now = utc_now()
    with Session(engine) as session:

        def run(status: str) -> int:
            row = Run(object="none", mode="custom", status=status, reason="why", ended_at=now)
            created = crud.create_run(session, run=row)
            assert created.id is not None
            return created.id

        interrupted, completed, tripped = run("interrupted"), run("completed"), run("aborted")
        safety = crud.add_event(session, run_id=tripped, t_s=3.0, kind="safety", message="limit")
        crud.add_event(session, run_id=None, t_s=None, kind="start", message="not an alarm")
        found = alarms.list_alarms(session, since=now - timedelta(minutes=1))
        keys = [a.key for a in found]
        assert sorted(keys) == sorted([f"run:{interrupted}", f"event:{safety.id}"])
        assert f"run:{completed}" not in keys and f"run:{tripped}" not in keys
        (run_alarm,) = [a for a in found if a.key == f"run:{interrupted}"]
        assert run_alarm.message == f"run #{interrupted} interrupted: why"
        with pytest.raises(alarms.UnknownAlarmError, match="did not end abnormally"):
            alarms.acknowledge(session, keys=[f"run:{completed}"], operator="sj")
        assert alarms.acknowledge(session, keys=keys, operator="sj") == 2
        assert alarms.acknowledge(session, keys=keys, operator="jb") == 0
        assert {a.acked_by for a in alarms.list_alarms(session, since=now)} == {"sj"}
        crud.delete_run(session, run_id=interrupted)  # its acknowledgement goes with it
        assert [a.key for a in alarms.list_alarms(session, since=now)] == [f"event:{safety.id}"]
    engine.dispose()
