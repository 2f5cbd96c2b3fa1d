"""HTTP to the service: where it is and the token, retries with backoff, typed answers, errors.

A request that got no answer (the connection refused, reset or timed out) or a 503 is sent
again, at most `Retry.attempts` times in all with a growing pause, when sending it twice does
no harm: a GET, or a PUT of absolute values (Call.idempotent). Any other request (a run's
start, an e-stop, a stop) is sent again only when it never left this machine (the connection
was refused), since the service may have acted on it. Every JSON answer is validated as its
route's model (routes.RESPONSES); an error answer becomes the exception of its kind
(errors.error_for)."""

from __future__ import annotations

import asyncio
import os
import time
from dataclasses import dataclass
from functools import cache
from typing import Any, TypeVar

import httpx
from pydantic import TypeAdapter

from antrum.client.calls import Call, Op, Sleep
from antrum.client.errors import AntrumError, ServiceUnreachable, error_for
from antrum.client.routes import EMPTY, FILES, RESPONSES

T = TypeVar("T")

DEFAULT_URL = "http://127.0.0.1:8000"
URL_VARIABLE = "ANTRUM_URL"
TOKEN_VARIABLE = "ANTRUM_API_TOKEN"
DEFAULT_TIMEOUT_S = 60.0
_CHUNK = 1 << 20


def service_url(url: str | None) -> str:
    """`url`, else ANTRUM_URL, else the default local service, without a trailing slash."""
    return (url or os.environ.get(URL_VARIABLE) or DEFAULT_URL).rstrip("/")


def service_token(token: str | None) -> str | None:
    return token or os.environ.get(TOKEN_VARIABLE) or None


def headers_for(token: str | None) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"} if token else {}


@dataclass(frozen=True)
class Retry:
    """At most `attempts` sends of a request, pausing first_s, then twice as long each time,
    never longer than max_s (a 503's Retry-After, if shorter than max_s, instead)."""

    attempts: int = 4
    first_s: float = 0.25
    max_s: float = 2.0

    def pause_s(self, attempt: int, retry_after: str | None = None) -> float:
        if retry_after is not None:
            try:
                return min(self.max_s, max(0.0, float(retry_after)))
            except ValueError:
                pass
        return float(min(self.max_s, self.first_s * 2**attempt))


@cache
def _adapter(kind: Any) -> TypeAdapter[Any]:
    return TypeAdapter(kind)


def typed(call: Call, status: int, body: Any) -> Any:
    """The answer's JSON as its route's model (routes.RESPONSES)."""
    kind = RESPONSES.get((call.method, call.route, status))
    if kind is None:
        raise AntrumError(
            f"{call.method} {call.path}: HTTP {status} is not an answer this client knows; "
            "is the server of another version?",
            status=status,
            method=call.method,
            path=call.path,
        )
    return _adapter(kind).validate_python(body)


def _check_known(call: Call) -> None:
    key = (call.method, call.route)
    known = key in FILES or key in EMPTY or any(k[:2] == key for k in RESPONSES)
    assert known, f"{key} is not in antrum.client.routes"


def _error(call: Call, response: httpx.Response) -> AntrumError:
    try:
        body: Any = response.json()
    except ValueError:
        body = response.text
    return error_for(response.status_code, body, call.method, call.path)


def _unreachable(call: Call, url: str, exc: Exception) -> ServiceUnreachable:
    what = f"{call.method} {call.path}"
    if isinstance(exc, httpx.ConnectError):
        said = f"no Antrum service answers at {url} ({exc}): start it (antrum serve) or give url="
    else:
        said = f"{what}: the connection to {url} was lost ({type(exc).__name__}: {exc})"
    return ServiceUnreachable(said, method=call.method, path=call.path)


def _may_resend(call: Call, exc: Exception | None) -> bool:
    """Whether a failed send may go again: an idempotent call, or one that never left."""
    return call.idempotent or isinstance(exc, httpx.ConnectError)


def _request(call: Call) -> dict[str, Any]:
    out: dict[str, Any] = {"params": call.params}
    if call.json is not None:
        out["json"] = call.json
    if call.timeout_s is not None:
        out["timeout"] = call.timeout_s
    return out


def _answer(call: Call, response: httpx.Response) -> Any:
    if call.answer == "bytes":
        return response.content
    if response.status_code == 204 or (call.method, call.route) in EMPTY:
        return None
    return typed(call, response.status_code, response.json())


class SyncTransport:
    """Blocking HTTP (httpx.Client) with the retry rule of the module docstring."""

    def __init__(self, http: httpx.Client, url: str, retry: Retry) -> None:
        self.http = http
        self.url = url
        self.retry = retry

    def send(self, call: Call) -> Any:
        _check_known(call)
        for attempt in range(self.retry.attempts):
            last = attempt == self.retry.attempts - 1
            try:
                if call.answer == "file":
                    return self._to_file(call)
                response = self.http.request(call.method, call.path, **_request(call))
            except httpx.TransportError as exc:
                if last or not _may_resend(call, exc):
                    raise _unreachable(call, self.url, exc) from None
                time.sleep(self.retry.pause_s(attempt))
                continue
            if response.status_code == 503 and call.idempotent and not last:
                time.sleep(self.retry.pause_s(attempt, response.headers.get("Retry-After")))
                continue
            if response.is_error:
                raise _error(call, response)
            return _answer(call, response)
        raise AssertionError("unreachable")  # pragma: no cover

    def _to_file(self, call: Call) -> Any:
        assert call.dest is not None
        partial = call.dest.with_name(call.dest.name + ".part")
        with self.http.stream(call.method, call.path, **_request(call)) as response:
            if response.is_error:
                response.read()
                raise _error(call, response)
            with partial.open("wb") as sink:
                for chunk in response.iter_bytes(_CHUNK):
                    sink.write(chunk)
            headers = dict(response.headers)
        partial.replace(call.dest)
        return headers

    def close(self) -> None:
        self.http.close()


class AsyncTransport:
    """The same over httpx.AsyncClient."""

    def __init__(self, http: httpx.AsyncClient, url: str, retry: Retry) -> None:
        self.http = http
        self.url = url
        self.retry = retry

    async def send(self, call: Call) -> Any:
        _check_known(call)
        for attempt in range(self.retry.attempts):
            last = attempt == self.retry.attempts - 1
            try:
                if call.answer == "file":
                    return await self._to_file(call)
                response = await self.http.request(call.method, call.path, **_request(call))
            except httpx.TransportError as exc:
                if last or not _may_resend(call, exc):
                    raise _unreachable(call, self.url, exc) from None
                await asyncio.sleep(self.retry.pause_s(attempt))
                continue
            if response.status_code == 503 and call.idempotent and not last:
                await asyncio.sleep(
                    self.retry.pause_s(attempt, response.headers.get("Retry-After"))
                )
                continue
            if response.is_error:
                raise _error(call, response)
            return _answer(call, response)
        raise AssertionError("unreachable")  # pragma: no cover

    async def _to_file(self, call: Call) -> Any:
        assert call.dest is not None
        partial = call.dest.with_name(call.dest.name + ".part")
        async with self.http.stream(call.method, call.path, **_request(call)) as response:
            if response.is_error:
                await response.aread()
                raise _error(call, response)
            with partial.open("wb") as sink:
                async for chunk in response.aiter_bytes(_CHUNK):
                    sink.write(chunk)
            headers = dict(response.headers)
        partial.replace(call.dest)
        return headers

    async def close(self) -> None:
        await self.http.aclose()


def drive(op: Op[T], transport: SyncTransport) -> T:
    """Run an operation with blocking calls; an error of a call is raised inside it (so it
    may handle it) and out of here if it does not."""
    answer: Any = None
    failure: BaseException | None = None
    while True:
        try:
            step = op.throw(failure) if failure is not None else op.send(answer)
        except StopIteration as stop:
            return stop.value
        answer, failure = None, None
        try:
            if isinstance(step, Sleep):
                time.sleep(step.seconds)
            else:
                answer = transport.send(step)
        except AntrumError as exc:
            failure = exc


async def adrive(op: Op[T], transport: AsyncTransport) -> T:
    """drive() with awaited calls and asyncio.sleep."""
    answer: Any = None
    failure: BaseException | None = None
    while True:
        try:
            step = op.throw(failure) if failure is not None else op.send(answer)
        except StopIteration as stop:
            return stop.value
        answer, failure = None, None
        try:
            if isinstance(step, Sleep):
                await asyncio.sleep(step.seconds)
            else:
                answer = await transport.send(step)
        except AntrumError as exc:
            failure = exc
