"""The stream's WebSocket, over the network (the `websockets` package) or into an app in this
process: each has `recv(timeout_s)` -> text (TimeoutError when nothing came) and `close()`."""

from __future__ import annotations

import asyncio
from typing import Any, Protocol

from antrum.client.errors import ServiceUnreachable


class SyncSocket(Protocol):
    def recv(self, timeout_s: float) -> str: ...

    def close(self) -> None: ...


class AsyncSocket(Protocol):
    async def recv(self, timeout_s: float) -> str: ...

    async def close(self) -> None: ...


class NetSocket:
    """websockets' blocking client."""

    def __init__(self, url: str, headers: dict[str, str]) -> None:
        from websockets.sync.client import connect

        try:
            self.ws = connect(url, additional_headers=headers, open_timeout=10, max_size=None)
        except OSError as exc:
            raise ServiceUnreachable(f"the stream at {url} does not answer ({exc})") from None

    def recv(self, timeout_s: float) -> str:
        return str(self.ws.recv(timeout=timeout_s))

    def close(self) -> None:
        self.ws.close()


class AsyncNetSocket:
    """websockets' asyncio client."""

    def __init__(self, ws: Any) -> None:
        self.ws = ws

    @classmethod
    async def open(cls, url: str, headers: dict[str, str]) -> AsyncNetSocket:
        from websockets.asyncio.client import connect

        try:
            ws = await connect(url, additional_headers=headers, open_timeout=10, max_size=None)
        except OSError as exc:
            raise ServiceUnreachable(f"the stream at {url} does not answer ({exc})") from None
        return cls(ws)

    async def recv(self, timeout_s: float) -> str:
        return str(await asyncio.wait_for(self.ws.recv(), timeout_s))

    async def close(self) -> None:
        await self.ws.close()
