"""The run queue (`client.queue`): add requests (a batch, at a position or beside a uid, once
per key), move, remove, clear, start (stop on a failed item, or go on), stop after the current
item, the state with its change token, and the history (re-queue, trim)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from antrum.client.calls import AsyncDriver, Call, Driver, get, one, send
from backend.api.public import (
    HistoryTrimmed,
    QueueAdded,
    QueueCleared,
    QueueHistory,
    QueueItemPublic,
    QueuePublic,
)

Entry = dict[str, Any]


def entry(request: dict[str, Any], name: str = "", key: str | None = None) -> Entry:
    """One item to add: a run request (as for `client.runs.start`), a name, a client's key
    (an entry whose key is already queued or ran is not added again)."""
    return {"request": request, "name": name, "key": key}


def add_call(
    entries: list[Entry],
    position: int | None,
    before: str | None,
    after: str | None,
    token: int | None,
) -> Call:
    body = {"items": entries, "position": position, "before": before, "after": after}
    body["token"] = token
    call = send("POST", "/api/queue/items", {k: v for k, v in body.items() if v is not None})
    # sent again after a lost answer only when every entry has a key: each is added once
    return replace(call, idempotent=all(e.get("key") for e in entries))


def move_call(uid: str, position: int | None, before: str | None, after: str | None) -> Call:
    body = {"position": position, "before": before, "after": after}
    return send("POST", "/api/queue/items/{uid}/move",
                {k: v for k, v in body.items() if v is not None}, uid=uid)  # fmt: skip


class Queue:
    def __init__(self, client: Driver) -> None:
        self.client = client

    def state(self) -> QueuePublic:
        return self.client._run(one(get("/api/queue")))

    def add(
        self,
        *entries: Entry,
        position: int | None = None,
        before: str | None = None,
        after: str | None = None,
        token: int | None = None,
    ) -> QueueAdded:
        """Add entries together (every one checked by the server before any goes in)."""
        return self.client._run(one(add_call(list(entries), position, before, after, token)))

    def move(
        self, uid: str, position: int | None = None, before: str | None = None,
        after: str | None = None,
    ) -> QueuePublic:  # fmt: skip
        return self.client._run(one(move_call(uid, position, before, after)))

    def remove(self, uid: str) -> None:
        self.client._run(one(send("DELETE", "/api/queue/items/{uid}", uid=uid)))

    def clear(self) -> QueueCleared:
        return self.client._run(one(send("DELETE", "/api/queue/items")))

    def start(self, on_failure: str | None = None) -> QueuePublic:
        body = None if on_failure is None else {"on_failure": on_failure}
        return self.client._run(one(send("POST", "/api/queue/start", body)))

    def stop(self) -> QueuePublic:
        """Stop after the current item (at once with none running)."""
        return self.client._run(one(send("POST", "/api/queue/stop")))

    def cancel_stop(self) -> QueuePublic:
        return self.client._run(one(send("DELETE", "/api/queue/stop")))

    def history(self, limit: int = 100, offset: int = 0) -> QueueHistory:
        return self.client._run(one(get("/api/queue/history", {"limit": limit, "offset": offset})))

    def requeue(self, uid: str) -> QueueItemPublic:
        call = send("POST", "/api/queue/history/{uid}/requeue", uid=uid)
        return self.client._run(one(call))

    def trim_history(self, keep: int) -> HistoryTrimmed:
        call = replace(send("DELETE", "/api/queue/history"), params={"keep": keep})
        return self.client._run(one(call))


class AsyncQueue:
    """Queue's methods, awaited."""

    def __init__(self, client: AsyncDriver) -> None:
        self.client = client

    async def state(self) -> QueuePublic:
        return await self.client._run(one(get("/api/queue")))

    async def add(
        self,
        *entries: Entry,
        position: int | None = None,
        before: str | None = None,
        after: str | None = None,
        token: int | None = None,
    ) -> QueueAdded:
        return await self.client._run(one(add_call(list(entries), position, before, after, token)))

    async def move(
        self, uid: str, position: int | None = None, before: str | None = None,
        after: str | None = None,
    ) -> QueuePublic:  # fmt: skip
        return await self.client._run(one(move_call(uid, position, before, after)))

    async def remove(self, uid: str) -> None:
        await self.client._run(one(send("DELETE", "/api/queue/items/{uid}", uid=uid)))

    async def clear(self) -> QueueCleared:
        return await self.client._run(one(send("DELETE", "/api/queue/items")))

    async def start(self, on_failure: str | None = None) -> QueuePublic:
        body = None if on_failure is None else {"on_failure": on_failure}
        return await self.client._run(one(send("POST", "/api/queue/start", body)))

    async def stop(self) -> QueuePublic:
        return await self.client._run(one(send("POST", "/api/queue/stop")))

    async def cancel_stop(self) -> QueuePublic:
        return await self.client._run(one(send("DELETE", "/api/queue/stop")))

    async def history(self, limit: int = 100, offset: int = 0) -> QueueHistory:
        call = get("/api/queue/history", {"limit": limit, "offset": offset})
        return await self.client._run(one(call))

    async def requeue(self, uid: str) -> QueueItemPublic:
        call = send("POST", "/api/queue/history/{uid}/requeue", uid=uid)
        return await self.client._run(one(call))

    async def trim_history(self, keep: int) -> HistoryTrimmed:
        call = replace(send("DELETE", "/api/queue/history"), params={"keep": keep})
        return await self.client._run(one(call))
