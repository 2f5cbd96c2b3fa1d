"""antrum.client's queue and pause against the real service: entries added with a key once,
placed and moved, run to the history, re-queued and cleared, typed by the routes' models; a
run paused and resumed; and the same through AsyncClient."""

from __future__ import annotations

import asyncio
import time
from typing import TYPE_CHECKING

from antrum.client import AsyncClient, Client, Conflict
from antrum.client.queue import entry
from backend.api.public import QueueAdded, QueueHistory, QueuePublic

if TYPE_CHECKING:
    from harness import Service

SHORT = {"object": "none", "mode": "custom", "duration_s": 2.0, "realtime": False}


def settled(lab: Client, done: int) -> QueuePublic:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        state = lab.queue.state()
        if state.state == "idle" and state.current is None and state.history_count >= done:
            return state
        time.sleep(0.1)
    raise AssertionError(lab.queue.state())


def test_the_queue_through_the_client(service: Service) -> None:
    with Client(service.url) as lab:
        added = lab.queue.add(entry(SHORT, "one", key="c-1"), entry(SHORT, "two"))
        assert isinstance(added, QueueAdded) and [i.name for i in added.added] == ["one", "two"]
        again = lab.queue.add(entry(SHORT, "one again", key="c-1"))
        assert again.added[0].uid == added.added[0].uid  # a key is added once
        lab.queue.add(entry(SHORT, "zero"), before=added.added[0].uid)
        moved = lab.queue.move(added.added[1].uid, position=0)
        assert [i.name for i in moved.items] == ["two", "zero", "one"]
        started = lab.queue.start(on_failure="continue")
        assert started.on_failure == "continue"
        state = settled(lab, done=3)
        assert state.reason == "the queue ran out"
        history = lab.queue.history()
        assert isinstance(history, QueueHistory) and history.count == 3
        assert [i.name for i in history.items][::-1] == ["two", "zero", "one"]
        assert all(i.status == "completed" and i.run_id for i in history.items)
        back = lab.queue.requeue(history.items[0].uid)
        assert back.status == "queued" and back.name == history.items[0].name
        assert lab.queue.clear().removed == 1
        assert lab.queue.trim_history(1).count == 1


def test_a_run_paused_and_resumed_through_the_client(service: Service) -> None:
    async def scenario() -> None:
        async with AsyncClient(service.url) as lab:
            run = await lab.start(
                object="none", mode="custom", duration_s=6.0, realtime=True, rate_hz=25.0
            )
            await asyncio.sleep(1.0)
            asked = await run.pause("ana")
            assert asked.asked == "pause"
            await asyncio.sleep(1.0)
            await run.resume("ana")
            ended = await run.wait(timeout=30, progress=False)
            assert ended.status == "completed"
            kinds = [e.kind for e in await run.events()]
            assert "suspend" in kinds and "resume" in kinds
            try:
                await run.pause()
            except Conflict:
                pass  # the run has ended: nothing to pause
            else:
                raise AssertionError("a pause of an ended run was taken")

    asyncio.run(scenario())
