"""The 3D view refuses what the API refuses: a Host header it does not serve (a DNS-rebinding
page reaching it under its own name) with 400, and a foreign page's Origin with 403, on its
page and on its WebSocket alike. Without this any site a browser on the lab's machine opens
could read the live scene (25 kB of it in 3 s), while the API refused the same page.

viser (1.x) serves both through websockets' `serve` with a `process_request` hook of its own
and offers no way to add one, so `install` hands viser's module a `websockets` whose
`asyncio.server.serve` puts `ViewAccess.check` in front of viser's hook; everything else is the
real module. The policy is the process's one view's (`set_policy`, by RingView.start).
"""

from __future__ import annotations

import http
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

import viser.infra._infra as viser_infra
import websockets
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})


def _hostname(value: str) -> str:
    """The name in a Host header or an origin (`name`, `name:port`, `[v6]:port`, a URL)."""
    try:
        text = value if "//" in value else f"//{value}"
        return (urlsplit(text).hostname or "").lower()
    except ValueError:
        return ""


def _port(origin: str) -> int | None:
    try:
        parts = urlsplit(origin)
        return parts.port or {"http": 80, "https": 443}.get(parts.scheme)
    except ValueError:
        return None


@dataclass(frozen=True)
class ViewAccess:
    """names: the host names served (loopback, the bind host, ANTRUM_ALLOWED_HOSTS);
    origin_ports(): the ports whose pages may use the view (its own, the dashboard's)."""

    names: frozenset[str]
    origin_ports: Callable[[], set[int]]

    @classmethod
    def of(
        cls, bind_host: str, allowed_hosts: tuple[str, ...], ports: Callable[[], set[int]]
    ) -> ViewAccess:
        names = (
            LOOPBACK_NAMES | {bind_host.strip("[]").lower()} | {h.lower() for h in allowed_hosts}
        )
        return cls(frozenset(names), ports)

    def check(self, request: Request) -> Response | None:
        """A refusal for a request the view must not answer, else None."""
        host = request.headers.get("Host", "")
        if _hostname(host) not in self.names:
            return _refuse(http.HTTPStatus.BAD_REQUEST, f"Host {host!r} is not served here")
        origin = request.headers.get("Origin")
        if origin is not None and origin != "null":
            ok = _hostname(origin) in self.names and _port(origin) in self.origin_ports()
            if not ok:
                return _refuse(http.HTTPStatus.FORBIDDEN, f"cross-origin request from {origin!r}")
        elif origin == "null":
            return _refuse(http.HTTPStatus.FORBIDDEN, "an opaque origin is refused")
        return None


def _refuse(status: http.HTTPStatus, text: str) -> Response:
    body = text.encode()
    headers = Headers([("Content-Type", "text/plain; charset=utf-8"),
                       ("Content-Length", str(len(body)))])  # fmt: skip
    return Response(status.value, status.phrase, headers, body)


_policy: ViewAccess | None = None


def set_policy(access: ViewAccess | None) -> None:
    """The policy every view served from now on is held to (None: none)."""
    global _policy
    _policy = access


def _guarded_serve(*args: Any, process_request: Any = None, **kwargs: Any) -> Any:
    def check(connection: Any, request: Request) -> Any:
        if _policy is not None and (refusal := _policy.check(request)) is not None:
            return refusal
        return None if process_request is None else process_request(connection, request)

    return websockets.asyncio.server.serve(*args, process_request=check, **kwargs)


class _Overlay:
    """A module with some attributes replaced; every other one is the module's own."""

    def __init__(self, real: Any, **replaced: Any) -> None:
        self._real, self._replaced = real, replaced

    def __getattr__(self, name: str) -> Any:
        return self._replaced[name] if name in self._replaced else getattr(self._real, name)


def install() -> None:
    """Put the check in front of viser's request hook (once per process)."""
    if isinstance(viser_infra.websockets, _Overlay):
        return
    server = _Overlay(websockets.asyncio.server, serve=_guarded_serve)
    viser_infra.websockets = _Overlay(  # type: ignore[assignment]
        websockets, asyncio=_Overlay(websockets.asyncio, server=server)
    )
