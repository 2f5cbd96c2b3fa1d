"""Client and AsyncClient: the lab service from a script, the same methods on both.

    with Client() as lab:                         # ANTRUM_URL, ANTRUM_API_TOKEN (or url=, token=)
        run = lab.start(object="gelatin-round", duration_s=60, realtime=False)
        run.wait()                                # a progress bar in a terminal or in Jupyter
        forces = run.samples()                    # every sample, a pandas DataFrame (SI)

The first request of a client reads the server's API version from /api/status and warns
(VersionMismatch) when it is not this client's; `version()` says both."""

from __future__ import annotations

import contextlib
import json
import time
import warnings
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import httpx

from antrum.client import frames, run_ops
from antrum.client.calls import Call, Op, get, one, send
from antrum.client.errors import VersionMismatch
from antrum.client.in_process import AppSocket, AsyncAppSocket, async_http, sync_http
from antrum.client.live import LiveSample, RunFollower, stream_url
from antrum.client.profiles import AsyncProfiles, Profiles
from antrum.client.protocols import AsyncProtocols, Protocols
from antrum.client.queue import AsyncQueue, Queue
from antrum.client.runs import AsyncRunHandle, AsyncRuns, RunHandle, Runs
from antrum.client.sockets import AsyncNetSocket, AsyncSocket, NetSocket, SyncSocket
from antrum.client.studies import AsyncStudies, Studies
from antrum.client.transport import (
    DEFAULT_TIMEOUT_S,
    AsyncTransport,
    Retry,
    SyncTransport,
    adrive,
    drive,
    headers_for,
    service_token,
    service_url,
)
from backend.api.public import API_VERSION, EstopPublic
from backend.api.schemas import ComparePublic, StatusPublic
from backend.runconfig.request import RunCreate

if TYPE_CHECKING:
    import pandas as pd

#: How long live() waits for a message before it asks whether the run has ended (s).
LIVE_POLL_S = 1.0


@dataclass(frozen=True)
class VersionReport:
    """This client's API version, the server's (None: it reports none), whether they agree."""

    client: str
    server: str | None

    @property
    def matches(self) -> bool:
        return self.server == self.client

    def sentence(self) -> str:
        if self.matches:
            return f"client and server speak API {self.client}"
        if self.server is None:
            said = "the server reports no API version (it is older than API 1.0)"
        else:
            said = f"the server speaks API {self.server}"
        return (
            f"{said}, this client API {self.client}: answers may not be what this client "
            "expects; use the antrum package of the server's version"
        )


def status_version() -> Op[VersionReport]:
    """GET /api/status read as plain JSON (an older server's status has no api_version)."""
    data = yield Call("GET", "/api/status", answer="bytes", idempotent=True)
    server = json.loads(data).get("api_version")
    return VersionReport(client=API_VERSION, server=None if server is None else str(server))


def estop_call() -> Call:
    """POST /api/estop: never sent twice by the client (the first may have vented)."""
    return send("POST", "/api/estop")


def compare_call(a: int, b: int, baseline: int | None, step: int | None) -> Call:
    return get("/api/compare", {"a": a, "b": b, "baseline": baseline, "step": step})


def _id(run: Any) -> int:
    return run if isinstance(run, int) else int(run.id)


class Client:
    """The lab service over HTTP (blocking). url: ANTRUM_URL or http://127.0.0.1:8000;
    token: ANTRUM_API_TOKEN; retry: how often a request that got no answer goes again."""

    def __init__(
        self,
        url: str | None = None,
        token: str | None = None,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        retry: Retry | None = None,
        check_version: bool = True,
        http: httpx.Client | None = None,
    ) -> None:
        self.url = service_url(url)
        self.token = service_token(token)
        self.headers = headers_for(self.token)
        http = http or httpx.Client(base_url=self.url, headers=self.headers, timeout=timeout_s)
        self.transport = SyncTransport(http, self.url, retry or Retry())
        self._version_due = check_version
        self._app: Any = None
        self._exit = contextlib.ExitStack()
        self.runs = Runs(self)
        self.studies = Studies(self)
        self.profiles = Profiles(self)
        self.protocols = Protocols(self)
        self.queue = Queue(self)

    @classmethod
    def from_app(cls, app: Any, token: str | None = None) -> Client:
        """A client of `app` (backend.api.main.create_app) in this process, its lifespan
        started now (close() ends it); no port, no retry."""
        stack = contextlib.ExitStack()
        http = stack.enter_context(sync_http(app, headers_for(token)))
        client = cls("http://127.0.0.1", token, http=http, retry=Retry(attempts=1))
        client._app, client._exit = http, stack
        return client

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.transport.close()
        self._exit.close()

    def _run(self, op: Op[Any]) -> Any:
        """Drive an operation (calls.py) with this client's transport."""
        if self._version_due:
            self._version_due = False
            self._warn_version(drive(status_version(), self.transport))
        return drive(op, self.transport)

    def _warn_version(self, report: VersionReport) -> None:
        if not report.matches:
            warnings.warn(VersionMismatch(report.sentence()), stacklevel=4)

    def version(self) -> VersionReport:
        return drive(status_version(), self.transport)

    def status(self) -> StatusPublic:
        return self._run(one(get("/api/status")))

    def start(self, request: RunCreate | dict[str, Any] | None = None, **fields: Any) -> RunHandle:
        """Start a run: POST /api/runs with `request` (a RunCreate, or its JSON) and the
        keywords over it (name, object, mode, duration_s, realtime, rate_hz, admittance,
        trajectory, protocol, ...). RunAlreadyLive when another run is live."""
        body = run_ops.request_body(request, fields)
        return RunHandle(self, self._run(one(run_ops.start(body))))

    def run(self, run_id: int) -> RunHandle:
        return self.runs.get(run_id)

    def comparison(
        self, a: Any, b: Any, baseline: Any = None, step: int | None = None
    ) -> ComparePublic:
        base = None if baseline is None else _id(baseline)
        return self._run(one(compare_call(_id(a), _id(b), base, step)))

    def compare(
        self, a: Any, b: Any, baseline: Any = None, step: int | None = None
    ) -> pd.DataFrame:
        """The paper's Table 3/4 of two ended runs (handles or ids) as a DataFrame
        (frames.compare_frame); baseline default: the run with admittance off."""
        return frames.compare_frame(self.comparison(a, b, baseline, step))

    def estop(self) -> EstopPublic:
        """Vent every bellow now and abort the live run; what really happened (vent
        confirmed or the worker killed, the outcome, how long). Sent once, never retried."""
        return self._run(one(estop_call()))

    def live(self, run: Any, timeout: float | None = None) -> Iterator[LiveSample]:
        """The run's streamed samples as they come, until it ends (at once if it has);
        TimeoutError when nothing came for `timeout` s."""
        handle = run if isinstance(run, RunHandle) else self.run(_id(run))
        follower = RunFollower(handle.id)
        socket = self._socket()
        try:
            if run_ops.ended(handle.refresh()):
                return
            quiet_since = time.monotonic()
            while not follower.ended:
                try:
                    text = socket.recv(LIVE_POLL_S)
                except TimeoutError:
                    if run_ops.ended(handle.refresh()):
                        return
                    if timeout is not None and time.monotonic() - quiet_since > timeout:
                        raise TimeoutError(
                            f"no sample of run {handle.id} for {timeout} s"
                        ) from None
                    continue
                for sample in follower.take(text):
                    quiet_since = time.monotonic()
                    yield sample
        finally:
            socket.close()

    def _socket(self) -> SyncSocket:
        if self._app is not None:
            return AppSocket(self._app, self.headers)
        return NetSocket(stream_url(self.url), self.headers)


class AsyncClient:
    """Client's methods, awaited (httpx.AsyncClient); `async with AsyncClient() as lab:`."""

    def __init__(
        self,
        url: str | None = None,
        token: str | None = None,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        retry: Retry | None = None,
        check_version: bool = True,
        http: httpx.AsyncClient | None = None,
    ) -> None:
        self.url = service_url(url)
        self.token = service_token(token)
        self.headers = headers_for(self.token)
        http = http or httpx.AsyncClient(base_url=self.url, headers=self.headers, timeout=timeout_s)
        self.transport = AsyncTransport(http, self.url, retry or Retry())
        self._version_due = check_version
        self._app: Any = None
        self._exit: contextlib.AsyncExitStack | None = None
        self.runs = AsyncRuns(self)
        self.studies = AsyncStudies(self)
        self.profiles = AsyncProfiles(self)
        self.protocols = AsyncProtocols(self)
        self.queue = AsyncQueue(self)

    @classmethod
    async def from_app(cls, app: Any, token: str | None = None) -> AsyncClient:
        """An AsyncClient of `app` in this process, its lifespan entered now (aclose() ends
        it): `lab = await AsyncClient.from_app(app)`."""
        stack = contextlib.AsyncExitStack()
        http = await stack.enter_async_context(async_http(app, headers_for(token)))
        client = cls("http://127.0.0.1", token, http=http, retry=Retry(attempts=1))
        client._app, client._exit = app, stack
        return client

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self.transport.close()
        if self._exit is not None:
            await self._exit.aclose()

    async def _run(self, op: Op[Any]) -> Any:
        if self._version_due:
            self._version_due = False
            report = await adrive(status_version(), self.transport)
            if not report.matches:
                warnings.warn(VersionMismatch(report.sentence()), stacklevel=3)
        return await adrive(op, self.transport)

    async def version(self) -> VersionReport:
        return await adrive(status_version(), self.transport)

    async def status(self) -> StatusPublic:
        return await self._run(one(get("/api/status")))

    async def start(
        self, request: RunCreate | dict[str, Any] | None = None, **fields: Any
    ) -> AsyncRunHandle:
        body = run_ops.request_body(request, fields)
        return AsyncRunHandle(self, await self._run(one(run_ops.start(body))))

    async def run(self, run_id: int) -> AsyncRunHandle:
        return await self.runs.get(run_id)

    async def comparison(
        self, a: Any, b: Any, baseline: Any = None, step: int | None = None
    ) -> ComparePublic:
        base = None if baseline is None else _id(baseline)
        return await self._run(one(compare_call(_id(a), _id(b), base, step)))

    async def compare(
        self, a: Any, b: Any, baseline: Any = None, step: int | None = None
    ) -> pd.DataFrame:
        return frames.compare_frame(await self.comparison(a, b, baseline, step))

    async def estop(self) -> EstopPublic:
        return await self._run(one(estop_call()))

    async def live(self, run: Any, timeout: float | None = None) -> AsyncIterator[LiveSample]:
        """`async for sample in lab.live(run):` (Client.live)."""
        handle = run if isinstance(run, AsyncRunHandle) else await self.run(_id(run))
        follower = RunFollower(handle.id)
        socket = await self._socket()
        try:
            if run_ops.ended(await handle.refresh()):
                return
            quiet_since = time.monotonic()
            while not follower.ended:
                try:
                    text = await socket.recv(LIVE_POLL_S)
                except TimeoutError:
                    if run_ops.ended(await handle.refresh()):
                        return
                    if timeout is not None and time.monotonic() - quiet_since > timeout:
                        raise TimeoutError(
                            f"no sample of run {handle.id} for {timeout} s"
                        ) from None
                    continue
                for sample in follower.take(text):
                    quiet_since = time.monotonic()
                    yield sample
        finally:
            await socket.close()

    async def _socket(self) -> AsyncSocket:
        if self._app is not None:
            return await AsyncAppSocket(self._app, self.headers).open()
        return await AsyncNetSocket.open(stream_url(self.url), self.headers)
