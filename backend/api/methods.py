"""Under /api, a path with no route is a JSON 404 and a method a route does not take is a 405
that lists the methods it does take. (Without this the page's static files, mounted at /,
answer both, with `Allow: GET, HEAD`, which is not true of /api/estop.) The routes and their
methods are read from the app's own OpenAPI document, once."""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from typing import Any

_HIDDEN = {"/api/stream": {"GET"}}  # the WebSocket is not in the OpenAPI document


class ApiMethodsMiddleware:
    def __init__(self, app: Any, openapi: Callable[[], dict[str, Any]]) -> None:
        self.app = app
        self.openapi = openapi
        self._table: list[tuple[re.Pattern[str], set[str]]] | None = None
        self._literal: dict[str, set[str]] | None = None

    def table(self) -> list[tuple[re.Pattern[str], set[str]]]:
        if self._table is None:
            paths = {p: {m.upper() for m in item} for p, item in self.openapi()["paths"].items()}
            paths.update(_HIDDEN)
            table = []
            for template, methods in paths.items():
                pattern = "/".join(
                    "[^/]+" if seg.startswith("{") else re.escape(seg)
                    for seg in template.split("/")
                )
                table.append((re.compile(f"^{pattern}$"), methods))
            self._table = table
        return self._table

    def literal(self) -> dict[str, set[str]]:
        """The methods of each path without parameters: they win over a template's."""
        if self._literal is None:
            paths = {p: {m.upper() for m in item} for p, item in self.openapi()["paths"].items()}
            paths.update(_HIDDEN)
            self._literal = {p: m for p, m in paths.items() if "{" not in p}
        return self._literal

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http" or not scope["path"].startswith("/api/"):
            await self.app(scope, receive, send)
            return
        allowed: set[str] = set()
        for pattern, methods in self.table():
            if pattern.match(scope["path"]):
                allowed |= methods
        exact = self.literal().get(scope["path"])
        if exact is not None:  # /api/profiles/compare is not /api/profiles/{profile_id}
            allowed = exact
        preflight = scope["method"] == "OPTIONS" and any(
            k.lower() == b"access-control-request-method" for k, _ in scope["headers"]
        )
        if scope["method"] in allowed or preflight:  # a CORS preflight is the CORS layer's
            await self.app(scope, receive, send)
            return
        if not allowed:
            await _answer(send, 404, f"no API route {scope['path'][:200]!r}", {})
            return
        allow = ", ".join(sorted(allowed))
        await _answer(send, 405, f"{scope['method']} is not allowed here: use {allow}",
                      {"allow": allow})  # fmt: skip


async def _answer(send: Any, status: int, detail: str, extra: dict[str, str]) -> None:
    body = json.dumps({"detail": detail}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", b"%d" % len(body))]
    headers += [(k.encode(), v.encode()) for k, v in extra.items()]
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})
