"""The run queue through the real server: items run one after the other into the history,
a batch is checked whole, keys add once, placement and moves, a pending stop, a failed item
stopping the queue (or not), a refused item, a restart that marks the running item and leaves
the queue stopped, and an e-stop that stops it for good."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from harness import Service

SHORT = {"mode": "custom", "duration_s": 2.0, "rate_hz": 25.0, "realtime": False}
REALTIME = {**SHORT, "duration_s": 30.0, "realtime": True}


def protocol_entry(name: str, duration_s: float, realtime: bool) -> dict[str, Any]:
    """A protocol run of two waves and a timed hold between them, inline."""
    wave = {"kind": "wave", "amplitude_m": 0.01, "frequency_hz": 0.5}
    steps = [
        {**wave, "name": "before", "duration_s": duration_s / 2},
        {"kind": "hold", "name": "rest", "duration_s": 1.0},
        {**wave, "name": "after", "duration_s": duration_s / 2},
    ]
    request = {"protocol": {"name": name, "steps": steps}, "rate_hz": 25.0, "realtime": realtime}
    return {"name": name, "request": request}


def entry(name: str, key: str | None = None, **request: Any) -> dict[str, Any]:
    return {"name": name, "key": key, "request": {**SHORT, **request}}


def add(service: Service, *entries: dict[str, Any], **where: Any) -> dict[str, Any]:
    response = service.post("/api/queue/items", {"items": list(entries), **where})
    assert response.status_code == 201, response.text
    return dict(response.json())


def ended(service: Service) -> int:
    return int(service.get("/api/queue")["history_count"])


def wait_queue(service: Service, done: int, timeout_s: float = 60.0) -> dict[str, Any]:
    """The queue once it is idle with `done` items in its history."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        queue = service.get("/api/queue")
        if queue["state"] == "idle" and queue["history_count"] >= done and not queue["current"]:
            return dict(queue)
        time.sleep(0.1)
    raise AssertionError(f"the queue did not settle: {service.get('/api/queue')}")


def test_items_run_in_order_into_the_history(service: Service) -> None:
    first = add(service, entry("a"), entry("b"))
    assert [i["name"] for i in first["added"]] == ["a", "b"]
    add(service, entry("first"), position=0)
    add(service, entry("after a"), after=first["added"][0]["uid"])
    names = [i["name"] for i in service.get("/api/queue")["items"]]
    assert names == ["first", "a", "after a", "b"]
    again = add(service, entry("keyed", key="k-1"))
    twice = add(service, entry("keyed again", key="k-1"))
    assert twice["added"][0]["uid"] == again["added"][0]["uid"]  # added once
    assert len(service.get("/api/queue")["items"]) == 5
    token = service.get("/api/queue")["token"]
    stale = service.post("/api/queue/items", {"items": [entry("late")], "token": token - 1})
    assert stale.status_code == 409 and "the queue changed" in stale.text

    assert service.post("/api/queue/start").status_code == 200
    queue = wait_queue(service, done=5)
    assert queue["reason"] == "the queue ran out" and queue["items"] == []
    history = service.get("/api/queue/history")["items"][::-1]
    assert [i["name"] for i in history] == ["first", "a", "after a", "b", "keyed"]
    assert all(i["status"] == "completed" and i["run_id"] for i in history)
    runs = [service.get(f"/api/runs/{i['run_id']}") for i in history]
    assert all(r["status"] == "completed" for r in runs)
    assert [r["id"] for r in runs] == sorted(r["id"] for r in runs)  # one after the other
    requeued = service.post(f"/api/queue/history/{history[0]['uid']}/requeue")
    assert requeued.status_code == 201 and requeued.json()["name"] == "first"
    assert service.client.delete("/api/queue/items").json()["removed"] == 1


def test_a_batch_is_checked_whole_and_a_bad_item_refused_naming_it(service: Service) -> None:
    before = len(service.get("/api/queue")["items"])
    response = service.post(
        "/api/queue/items", {"items": [entry("fine"), entry("bad", object="gelatin-square")]}
    )
    assert response.status_code == 422, response.text
    loc = response.json()["detail"][0]["loc"]
    assert loc[:4] == ["body", "items", 1, "request"] and "object" in loc
    assert len(service.get("/api/queue")["items"]) == before  # none of the batch went in


def test_a_failed_item_stops_the_queue_unless_it_goes_on(service_factory: Any) -> None:
    # a force limit of 0.2 N: the wave into the round gelatin (about 1 N) trips it
    service = service_factory(env={"ANTRUM_FORCE_LIMIT_N": "0.2"})
    trip = entry("trips", duration_s=20.0, trajectory={"frequency_hz": 0.5})
    trip["request"]["admittance"] = "off"
    add(service, trip, entry("after the trip", object="none"))
    service.post("/api/queue/start")
    queue = wait_queue(service, done=1)
    history = service.get("/api/queue/history")["items"]
    assert history[0]["status"] == "aborted" and "safety limit" in history[0]["reason"]
    assert queue["reason"].startswith(f"stopped: “trips” (item {history[0]['uid']}) ended aborted")
    assert [i["name"] for i in queue["items"]] == ["after the trip"]
    service.post("/api/queue/start", {"on_failure": "continue"})
    wait_queue(service, done=2)
    assert service.get("/api/queue/history")["items"][0]["status"] == "completed"


def test_a_pending_stop_lets_the_current_item_finish(service: Service) -> None:
    done = ended(service)
    add(service, entry("long", **{**REALTIME, "duration_s": 3.0}), entry("never"))
    service.post("/api/queue/start")
    deadline = time.monotonic() + 10
    while service.get("/api/queue")["current"] is None and time.monotonic() < deadline:
        time.sleep(0.05)
    stopping = service.post("/api/queue/stop").json()
    assert stopping["stop_pending"] and stopping["state"] == "running"
    queue = wait_queue(service, done=done + 1)
    assert "stopped after “long” (item " in queue["reason"]
    assert [i["name"] for i in queue["items"]] == ["never"]
    service.client.delete("/api/queue/items")


def test_an_estop_stops_the_queue_for_good(service: Service) -> None:
    done = ended(service)
    add(service, entry("live", **REALTIME), entry("must not run"))
    service.post("/api/queue/start")
    deadline = time.monotonic() + 10
    while service.get("/api/queue")["current"] is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert service.post("/api/estop").json()["vent_confirmed"]
    queue = wait_queue(service, done=done + 1)
    assert queue["reason"] == "stopped: an emergency stop"
    time.sleep(1.0)  # the queue does not start the next item on its own
    queue = service.get("/api/queue")
    assert queue["state"] == "idle" and [i["name"] for i in queue["items"]] == ["must not run"]
    assert service.get("/api/queue/history")["items"][0]["status"] == "aborted"
    service.client.delete("/api/queue/items")


def test_a_server_restart_marks_the_running_item_and_leaves_the_queue_stopped(
    service_factory: Any,
) -> None:
    service = service_factory()
    # three protocol runs, the server SIGKILLed during the second
    add(service, protocol_entry("one", 2.0, False), protocol_entry("killed", 30.0, True),
        protocol_entry("third", 2.0, False))  # fmt: skip
    service.post("/api/queue/start")
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        current = service.get("/api/queue")["current"]
        if current is not None and current["name"] == "killed":
            break
        time.sleep(0.05)
    service.wait_steps(current["run_id"], 25)
    service.kill()
    service.start()
    queue = service.get("/api/queue")
    assert queue["state"] == "idle" and "the server restarted" in queue["reason"]
    assert [i["name"] for i in queue["items"]] == ["third"]
    history = service.get("/api/queue/history")["items"]
    assert [(i["name"], i["status"]) for i in history] == [
        ("killed", "interrupted"),
        ("one", "completed"),
    ]
    run = service.get(f"/api/runs/{history[0]['run_id']}")
    assert run["status"] == "interrupted" and run["mode"] == "protocol"
    assert run["name"] == "killed"  # a request without a name of its own takes the item's
    stored = service.stored_samples(run["id"])  # bellow-samples: five a step
    assert run["n_samples"] >= 25 and 5 * run["n_samples"] == stored  # kept and counted
    time.sleep(1.0)
    assert service.get("/api/status")["live_run_id"] is None  # nothing started on its own
