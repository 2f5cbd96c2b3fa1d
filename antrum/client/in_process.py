"""The service's app in this process, for tests: `Client.from_app(app)` and
`AsyncClient.from_app(app)` run its lifespan (worker, writer: the real ones) and send their
requests and the stream straight to it, without a port.

Starlette (which the app is built on, so it is there whenever an app is) is imported here only
when an app is given: antrum.client itself imports neither it nor FastAPI."""

from __future__ import annotations

import asyncio
import contextlib
import warnings
from collections.abc import AsyncIterator, Iterator
from typing import Any

import httpx

#: The Host the requests name: one the service's guard serves.
BASE_URL = "http://127.0.0.1"


@contextlib.contextmanager
def sync_http(app: Any, headers: dict[str, str]) -> Iterator[httpx.Client]:
    """Starlette's TestClient (an httpx.Client) with the app's lifespan running."""
    from starlette.testclient import TestClient

    with warnings.catch_warnings():  # starlette would rather have httpx2; httpx is ours
        warnings.filterwarnings("ignore", "Using `httpx` with `starlette.testclient`")
        client = TestClient(app, base_url=BASE_URL, headers=headers)
    with client as http:
        yield http


class AppSocket:
    """TestClient's WebSocket session (its receive has no timeout: the stream's messages
    come at least with every status, several a second)."""

    def __init__(self, http: Any, headers: dict[str, str]) -> None:
        self.context = http.websocket_connect("ws://127.0.0.1/api/stream", headers=headers)
        self.session = self.context.__enter__()

    def recv(self, timeout_s: float) -> str:
        return str(self.session.receive_text())

    def close(self) -> None:
        self.context.__exit__(None, None, None)


@contextlib.asynccontextmanager
async def async_http(app: Any, headers: dict[str, str]) -> AsyncIterator[httpx.AsyncClient]:
    """httpx's ASGI transport with the app's lifespan entered around it."""
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(
            transport=transport, base_url=BASE_URL, headers=headers
        ) as http:
            yield http


class AsyncAppSocket:
    """A WebSocket into the app by ASGI messages: connect, then its sends as text."""

    def __init__(self, app: Any, headers: dict[str, str]) -> None:
        self.app = app
        self.headers = [(b"host", b"127.0.0.1")]
        self.headers += [(k.lower().encode(), v.encode()) for k, v in headers.items()]
        self.inbox: asyncio.Queue[dict[str, Any]] = asyncio.Queue()
        self.outbox: asyncio.Queue[dict[str, Any]] = asyncio.Queue()
        self.task: asyncio.Task[Any] | None = None

    async def open(self) -> AsyncAppSocket:
        scope = {
            "type": "websocket",
            "asgi": {"version": "3.0"},
            "scheme": "ws",
            "path": "/api/stream",
            "raw_path": b"/api/stream",
            "root_path": "",
            "query_string": b"",
            "headers": self.headers,
            "client": ("127.0.0.1", 50000),
            "server": ("127.0.0.1", 80),
            "subprotocols": [],
            "state": {},
        }
        self.task = asyncio.create_task(self.app(scope, self.inbox.get, self.outbox.put))
        await self.inbox.put({"type": "websocket.connect"})
        first = await self.outbox.get()
        if first["type"] != "websocket.accept":
            raise ConnectionError(f"the app refused the stream: {first}")
        return self

    async def recv(self, timeout_s: float) -> str:
        message = await asyncio.wait_for(self.outbox.get(), timeout_s)
        if message["type"] != "websocket.send":
            raise ConnectionError(f"the stream closed: {message}")
        return str(message.get("text") or message.get("bytes", b"").decode())

    async def close(self) -> None:
        await self.inbox.put({"type": "websocket.disconnect", "code": 1000})
        if self.task is not None:
            with contextlib.suppress(asyncio.TimeoutError, asyncio.CancelledError, Exception):
                await asyncio.wait_for(self.task, 2.0)
