"""Fan-out of live messages to WebSocket clients, each with its own bounded queue.

`publish` may be called from any thread: it serialises the message once and hands it to the
event loop. Each client queue keeps the newest `queue_size` messages; when a client is too slow
the oldest message is dropped for that client only, so no client can block the loop, the worker
or the others.
"""

from __future__ import annotations

import asyncio
import json
from typing import Any


class StreamHub:
    def __init__(self, queue_size: int = 256) -> None:
        self.queue_size = queue_size
        self._loop: asyncio.AbstractEventLoop | None = None
        self._clients: set[asyncio.Queue[str]] = set()
        self.dropped = 0
        self.published = 0

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop

    @property
    def n_clients(self) -> int:
        return len(self._clients)

    def subscribe(self) -> asyncio.Queue[str]:
        queue: asyncio.Queue[str] = asyncio.Queue(maxsize=self.queue_size)
        self._clients.add(queue)
        return queue

    def unsubscribe(self, queue: asyncio.Queue[str]) -> None:
        self._clients.discard(queue)

    def publish(self, message: dict[str, Any]) -> None:
        """Send a JSON-ready message to every client (thread-safe, never blocks)."""
        loop = self._loop
        if loop is None or loop.is_closed() or not self._clients:
            return
        text = json.dumps(message, allow_nan=False, default=_default)
        try:
            loop.call_soon_threadsafe(self._fanout, text)
        except RuntimeError:  # the loop closed between the check and the call
            return

    def _fanout(self, text: str) -> None:
        self.published += 1
        for queue in list(self._clients):
            if queue.full():
                queue.get_nowait()
                self.dropped += 1
            queue.put_nowait(text)


def _default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if hasattr(value, "isoformat"):
        return value.isoformat()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")
