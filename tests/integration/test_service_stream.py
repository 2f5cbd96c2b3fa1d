"""The live stream: decimated samples equal to the stored ones, events and run ends, and a
client that never reads does not slow the loop (its own bounded queue drops the oldest)."""

from __future__ import annotations

import asyncio
import json
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest
from websockets.sync.client import connect

from backend.runs.stream_hub import StreamHub

if TYPE_CHECKING:
    from harness import Service

STREAM_HZ = 20.0  # the default setting


def receive_until_run_end(ws: Any, run_id: int, timeout_s: float = 30.0) -> list[dict[str, Any]]:
    messages: list[dict[str, Any]] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        message = json.loads(ws.recv(timeout=deadline - time.monotonic()))
        messages.append(message)
        if message["type"] == "run" and message["run_id"] == run_id:
            return messages
    raise AssertionError("no run end on the stream")


@pytest.mark.alone  # a 3 s real-time run at 100 Hz within 4.5 s of wall time
def test_stream_carries_decimated_samples_events_and_the_run_end(service: Service) -> None:
    ws_url = service.url.replace("http", "ws") + "/api/stream"
    # idle_client never reads: its socket backs up (max_queue 16), as a stalled browser tab would.
    with connect(ws_url) as ws, connect(ws_url, close_timeout=1) as idle_client:
        run = service.start_run(
            object="gelatin-round", mode="custom", rate_hz=100.0, duration_s=3.0, realtime=True
        )
        messages = receive_until_run_end(ws, run["id"])
        ended = service.wait_run(run["id"])
        assert idle_client is not None  # it never read a message during the run
    wall_s = np.datetime64(ended["ended_at"][:26]) - np.datetime64(ended["started_at"][:26])
    assert wall_s / np.timedelta64(1, "s") < 3.0 + 1.5  # the loop kept real time
    kinds = {m["type"] for m in messages}
    assert {"samples", "event", "status", "run"} <= kinds
    batches = [m for m in messages if m["type"] == "samples" and m["run_id"] == run["id"]]
    t = np.concatenate([m["t_s"] for m in batches])
    steps = np.concatenate([m["step"] for m in batches])
    assert np.all(np.diff(t) >= 1 / STREAM_HZ - 1e-9)  # decimated to stream_hz of run time
    assert abs(len(t) - 3.0 * STREAM_HZ) <= 2  # ... and nothing lost for a reading client
    stored = service.client.get(f"/api/runs/{run['id']}/samples").json()
    for m in batches:  # a stored reading is the sensor's decimal value: within an ulp of its float
        for k, step in enumerate(m["step"]):
            np.testing.assert_array_max_ulp(m["disp_m"][k], stored["disp_m"][step], maxulp=1)
            np.testing.assert_array_max_ulp(m["force_n"][k], stored["force_n"][step], maxulp=1)
    assert steps[0] == 0
    assert messages[-1]["status"] == "completed"


def test_hub_drops_the_oldest_message_of_a_full_client_only() -> None:
    async def scenario() -> tuple[list[str], list[str], int]:
        hub = StreamHub(queue_size=3)
        hub.bind(asyncio.get_running_loop())
        slow, fast = hub.subscribe(), hub.subscribe()
        got_fast = []
        for i in range(5):
            hub.publish({"i": i})
            await asyncio.sleep(0)  # let the fan-out run
            got_fast.append(fast.get_nowait())
        slow_items = [slow.get_nowait() for _ in range(slow.qsize())]
        return slow_items, got_fast, hub.dropped

    slow_items, got_fast, dropped = asyncio.run(scenario())
    assert [json.loads(x)["i"] for x in slow_items] == [2, 3, 4]
    assert [json.loads(x)["i"] for x in got_fast] == [0, 1, 2, 3, 4]
    assert dropped == 2
