"""What a foreign web page cannot do: the request checks every HTTP request and WebSocket
passes before any route sees it (a plain ASGI middleware, so it also covers the stream).

1. Host: the Host header must name this server (the bind host, localhost, 127.0.0.1, ::1, or
   one of `allowed_hosts`), else 400: a DNS-rebinding page reaches us under its own name.
2. Origin: a mutating request (POST, PUT, PATCH, DELETE) or a WebSocket that carries an Origin
   must come from this server's own origin (or one of `cors_origins`), else 403. Browsers send
   Origin on every cross-origin request; curl and scripts send none and are not affected.
3. Content type: a mutating request's body must be JSON (multipart/form-data too for the
   calibration upload), else 415; a request without a body needs none. This refuses the
   "simple" text/plain POST a page can send without a CORS preflight.
4. Token: with `api_token` set, every /api request and the stream need it (`Authorization:
   Bearer <token>`; the stream also takes `?token=`, since a browser WebSocket cannot send
   headers), except /api/health; `open_reads_on_loopback` keeps GETs open to loopback clients.
   Compared in constant time. The page's static files stay open (it asks for the token).
5. Size: a mutating request's JSON body is read here, before any route parses it, up to
   `json_body_max_bytes`: one that declares more is refused with 413 unread, one that streams
   more is refused at the first byte past the limit (the rest is never read or held). An 80 MB
   body of floats parsed by pydantic held the event loop and the e-stop for a second. The
   calibration upload is read by its route, capped at `upload_max_bytes` as it streams.
"""

from __future__ import annotations

import json
import secrets
from collections.abc import Awaitable, Callable, MutableMapping
from dataclasses import dataclass
from typing import Any
from urllib.parse import parse_qs, urlsplit

from backend.settings import is_loopback

Scope = MutableMapping[str, Any]
ASGIApp = Callable[[Scope, Callable[[], Awaitable[Any]], Callable[[Any], Awaitable[None]]],
                   Awaitable[None]]  # fmt: skip

MUTATING = {"POST", "PUT", "PATCH", "DELETE"}
JSON = "application/json"
MULTIPART_PATHS = {"/api/calibrations"}
OPEN_PATHS = {"/api/health"}


@dataclass(frozen=True)
class GuardConfig:
    bind_host: str
    allowed_hosts: tuple[str, ...]
    cors_origins: tuple[str, ...]
    api_token: str | None
    open_reads_on_loopback: bool
    json_body_max_bytes: int = 262_144
    upload_max_bytes: int = 10_000_000

    def host_allowed(self, host: str) -> bool:
        names = {"localhost", "127.0.0.1", "::1", self.bind_host.strip("[]").lower()}
        return host in names or host in {h.lower() for h in self.allowed_hosts}


def _hostname(host_header: str) -> str:
    """The name in a Host header (`name`, `name:port`, `[v6]:port`), lower case."""
    try:
        return (urlsplit(f"//{host_header}").hostname or "").lower()
    except ValueError:
        return ""


class RequestRefusedError(Exception):
    def __init__(self, status: int, detail: str, headers: dict[str, str] | None = None) -> None:
        super().__init__(detail)
        self.status, self.detail, self.headers = status, detail, headers or {}


def check(config: GuardConfig, scope: Scope) -> None:
    """Raise RequestRefusedError when the request must not reach the routes."""
    headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
    host_header = headers.get("host", "")
    if not config.host_allowed(_hostname(host_header)):
        raise RequestRefusedError(
            400,
            f"Host {host_header!r} is not a name this server serves: add it to "
            "ANTRUM_ALLOWED_HOSTS if it is yours",
        )
    method = "WS" if scope["type"] == "websocket" else scope["method"]
    origin = headers.get("origin")
    if origin is not None and (method in MUTATING or method == "WS"):
        own = {f"{scheme}://{host_header}".lower() for scheme in ("http", "https", "ws", "wss")}
        if origin.lower() not in own and origin not in config.cors_origins:
            raise RequestRefusedError(403, f"cross-origin request from {origin!r} refused")
    if method in MUTATING:
        _check_content_type(scope["path"], headers)
    _check_token(config, scope, headers, method)
    if method in MUTATING:
        declared = headers.get("content-length", "")
        limit = body_limit(config, scope["path"])
        if declared.isdigit() and int(declared) > limit:
            raise _too_large(config, scope["path"])


def body_limit(config: GuardConfig, path: str) -> int:
    """The largest body (bytes) a mutating request to `path` may send."""
    return config.upload_max_bytes if path in MULTIPART_PATHS else config.json_body_max_bytes


def _too_large(config: GuardConfig, path: str) -> RequestRefusedError:
    setting = "ANTRUM_UPLOAD_MAX_BYTES" if path in MULTIPART_PATHS else "ANTRUM_JSON_BODY_MAX_BYTES"
    return RequestRefusedError(
        413, f"the request body is larger than {body_limit(config, path)} bytes ({setting})"
    )


async def read_json_body(
    config: GuardConfig, scope: Scope, receive: Callable[[], Awaitable[Any]]
) -> Callable[[], Awaitable[Any]]:
    """Read a mutating request's whole body up to its limit (RequestRefusedError past it) and
    return a `receive` that hands it to the route in one message, then the client's own."""
    limit = body_limit(config, scope["path"])
    chunks: list[bytes] = []
    size = 0
    while True:
        message = await receive()
        if message["type"] != "http.request":  # the client went away: let the route see it
            first = message
            break
        chunk = message.get("body", b"")
        size += len(chunk)
        if size > limit:
            raise _too_large(config, scope["path"])
        chunks.append(chunk)
        if not message.get("more_body", False):
            first = {"type": "http.request", "body": b"".join(chunks), "more_body": False}
            break
    delivered = False

    async def replay() -> Any:
        nonlocal delivered
        if not delivered:
            delivered = True
            return first
        return await receive()

    return replay


def _check_content_type(path: str, headers: dict[str, str]) -> None:
    media = headers.get("content-type", "").split(";", 1)[0].strip().lower()
    allowed = {JSON, "multipart/form-data"} if path in MULTIPART_PATHS else {JSON}
    if not media:
        if headers.get("content-length", "0") not in ("", "0") or "transfer-encoding" in headers:
            raise RequestRefusedError(
                415, f"a request body needs Content-Type: {' or '.join(sorted(allowed))}"
            )
        return
    if media not in allowed:
        raise RequestRefusedError(415, f"Content-Type {media!r} is not accepted here: send {JSON}")


def _check_token(config: GuardConfig, scope: Scope, headers: dict[str, str], method: str) -> None:
    token = config.api_token
    path = scope["path"]
    if token is None or not path.startswith("/api") or path in OPEN_PATHS:
        return
    client = scope.get("client") or ("", 0)
    if method in ("GET", "HEAD") and config.open_reads_on_loopback and is_loopback(client[0]):
        return
    scheme, _, given = headers.get("authorization", "").partition(" ")
    if scheme.lower() != "bearer":
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        given = query.get("token", [""])[0] if method == "WS" else ""
    if not secrets.compare_digest(given.strip().encode(), token.encode()):
        raise RequestRefusedError(
            401,
            "this endpoint needs 'Authorization: Bearer <token>' (the ANTRUM_API_TOKEN)",
            {"WWW-Authenticate": "Bearer"},
        )


class GuardMiddleware:
    def __init__(self, app: ASGIApp, config: GuardConfig) -> None:
        self.app = app
        self.config = config

    async def __call__(self, scope: Scope, receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        try:
            check(self.config, scope)
            reads_json = scope["type"] == "http" and scope["method"] in MUTATING
            if reads_json and scope["path"] not in MULTIPART_PATHS:
                receive = await read_json_body(self.config, scope, receive)
        except RequestRefusedError as refusal:
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008, "reason": refusal.detail})
                return
            body = json.dumps({"detail": refusal.detail}).encode()
            headers = [(b"content-type", b"application/json"),
                       (b"content-length", str(len(body)).encode())]  # fmt: skip
            headers += [(k.lower().encode(), v.encode()) for k, v in refusal.headers.items()]
            await send({"type": "http.response.start", "status": refusal.status,
                        "headers": headers})  # fmt: skip
            await send({"type": "http.response.body", "body": body})
            return
        await self.app(scope, receive, send)
