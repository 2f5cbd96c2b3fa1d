"""Notifications through Apprise to a local webhook the test starts: an e-stop and the run it
aborted, a protocol hold waiting for the operator, the queue's end, each recorded as a
`notification` event with its outcome; and a receiver that never answers, which delays
neither the loop's deadlines nor the e-stop."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import pytest
from harness import Service, free_port


class Receiver:
    """A webhook on 127.0.0.1 that keeps every JSON body posted to it."""

    def __init__(self) -> None:
        self.bodies: list[dict[str, Any]] = []
        received = self.bodies

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length", 0))
                received.append(json.loads(self.rfile.read(length)))
                self.send_response(200)
                self.end_headers()

            def log_message(self, *args: Any) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.port = self.server.server_address[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def wait(self, n: int, timeout_s: float = 15.0) -> list[dict[str, Any]]:
        deadline = time.monotonic() + timeout_s
        while len(self.bodies) < n and time.monotonic() < deadline:
            time.sleep(0.05)
        return list(self.bodies)


@pytest.fixture
def receiver() -> Iterator[Receiver]:
    hook = Receiver()
    yield hook
    hook.server.shutdown()


def notified(service: Service, about: str, run_id: int | None) -> dict[str, Any]:
    events = service.events(run_id, "notification", at_least=1)
    mine = [e for e in events if e["data"]["about"] == about]
    assert mine, f"no {about} notification among {events}"
    return dict(mine[0])


def test_the_lab_hears_of_an_estop_a_hold_and_the_queues_end(
    service_factory: Any, receiver: Receiver
) -> None:
    url = f"json://127.0.0.1:{receiver.port}/antrum"
    service = service_factory(env={"ANTRUM_NOTIFY_URLS": json.dumps([url])})
    run = service.start_run(mode="custom", duration_s=30.0, rate_hz=25.0, realtime=True)
    service.wait_steps(run["id"], 10)
    assert service.post("/api/estop").json()["vent_confirmed"]
    bodies = receiver.wait(2)
    titles = [b["title"] for b in bodies]
    assert f"Antrum: emergency stop (run {run['id']})" in titles
    assert f"Antrum: run {run['id']} aborted" in titles
    event = notified(service, "estop", run["id"])
    assert event["data"]["ok"] is True
    assert event["data"]["targets"] == [f"json://127.0.0.1:{receiver.port}"]  # no secrets

    hold = {"name": "sampling", "steps": [
        {"kind": "wave", "name": "waves", "duration_s": 1.0, "frequency_hz": 0.5},
        {"kind": "hold", "name": "sample", "until_continue": True, "timeout_s": 2.0,
         "expected_s": 1.0, "note": "take the sample, then continue"},
    ]}  # fmt: skip
    waiting = service.start_run(protocol=hold, rate_hz=25.0, realtime=False)
    service.wait_run(waiting["id"])
    (body,) = [b for b in receiver.wait(3) if "waiting for the operator" in b["title"]]
    assert "take the sample, then continue" in body["message"]

    entries = [{"request": {"mode": "custom", "duration_s": 2.0, "realtime": False}}]
    service.post("/api/queue/items", {"items": entries})
    service.post("/api/queue/start")
    assert any(b["title"] == "Antrum: the run queue ended" for b in receiver.wait(4))


@pytest.mark.alone  # deadlines and the e-stop's answer are bounds on wall time
def test_a_receiver_that_never_answers_delays_nothing(service_factory: Any) -> None:
    """A socket that accepts and never answers: Apprise waits its read time-out in the
    notifier's thread while a 50 Hz real-time run goes on and an e-stop answers."""
    silent = socket.socket()
    silent.bind(("127.0.0.1", free_port()))
    silent.listen(16)
    port = silent.getsockname()[1]
    try:
        url = f"json://127.0.0.1:{port}/antrum?rto=20&cto=20"
        service = service_factory(env={"ANTRUM_NOTIFY_URLS": json.dumps([url])})
        holds = {"name": "holds", "steps": [
            {"kind": "hold", "name": "meal", "until_continue": True, "timeout_s": 30.0,
             "expected_s": 3.0},
            {"kind": "wave", "name": "waves", "duration_s": 3.0, "frequency_hz": 0.5},
        ]}  # fmt: skip
        run = service.start_run(protocol=holds, rate_hz=50.0, realtime=True)
        service.wait_steps(run["id"], 150)  # 3 s in the hold: its notification hangs
        go = service.client.post(f"/api/runs/{run['id']}/continue", json={"operator": "ana"})
        assert go.status_code == 200, go.text
        ended = service.wait_run(run["id"], timeout_s=30)
        assert ended["status"] == "completed"
        stats = service.get("/api/status")["loop"]["last_run"]
        assert stats["run_id"] == run["id"] and stats["paced_steps"] >= 300
        assert stats["missed_deadlines"] == 0, stats
        # and the hold's notification was still hanging all along (20 s read time-out)
        assert service.events(run["id"], "notification") == []
        live = service.start_run(mode="custom", duration_s=30.0, rate_hz=50.0, realtime=True)
        service.wait_steps(live["id"], 20)
        start = time.perf_counter()
        answer = service.post("/api/estop").json()
        elapsed_ms = (time.perf_counter() - start) * 1e3
        assert answer["vent_confirmed"] and elapsed_ms < 250, (answer, elapsed_ms)
        assert service.wait_run(live["id"])["status"] == "aborted"
    finally:
        silent.close()
