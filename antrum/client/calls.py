"""The client's operations without input or output of their own (sans-IO): each is a generator
that yields what it needs, a `Call` to the service or a `Sleep`, and is sent back the answer.

One definition of every operation (start, wait with progress, page the samples, follow a job)
serves both clients: `Client` drives it with blocking HTTP and time.sleep, `AsyncClient` with
httpx's async client and asyncio.sleep (drive / adrive in transport.py)."""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol, TypeVar

T = TypeVar("T")

#: What a Call answers: the route's JSON validated as the route's model (routes.RESPONSES),
#: the body's bytes, or the body streamed to `dest`.
Answer = Literal["model", "bytes", "file"]


@dataclass(frozen=True)
class Call:
    """One request: `route` the path as the API declares it ("/api/runs/{run_id}"), filled in
    from `path_params`; `idempotent`: may be sent again when its answer was lost (a GET, a PUT
    of absolute values) — anything else is sent again only when it never left this machine."""

    method: str
    route: str
    path_params: dict[str, Any] = field(default_factory=dict)
    params: dict[str, Any] | None = None
    json: Any = None
    answer: Answer = "model"
    dest: Path | None = None
    timeout_s: float | None = None
    idempotent: bool = False

    @property
    def path(self) -> str:
        return self.route.format(**self.path_params)


@dataclass(frozen=True)
class Sleep:
    seconds: float


Op = Generator[Call | Sleep, Any, T]


def get(route: str, /, params: dict[str, Any] | None = None, **path_params: Any) -> Call:
    """A GET (idempotent) of `route` with its JSON answer."""
    query = None if params is None else {k: v for k, v in params.items() if v is not None}
    return Call("GET", route, path_params, params=query, idempotent=True)


def send(method: str, route: str, /, body: Any = None, **path_params: Any) -> Call:
    """A mutating request (not idempotent unless it is a PUT, which sets absolute values)."""
    return Call(method, route, path_params, json=body, idempotent=method == "PUT")


def one(call: Call) -> Op[Any]:
    """The operation of a single call: its answer."""
    return (yield call)


class Driver(Protocol):
    """What drives an operation with blocking calls (Client): the handles hold one."""

    def _run(self, op: Op[Any]) -> Any: ...


class AsyncDriver(Protocol):
    """... with awaited calls (AsyncClient)."""

    async def _run(self, op: Op[Any]) -> Any: ...
