"""The client's HTTP without a server (httpx.MockTransport): the exception of each answer,
which requests are sent again and which never, the version check, the URL and token from the
environment."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import httpx
import pytest

from antrum.client import (
    API_VERSION,
    AuthFailed,
    Client,
    Conflict,
    NotFound,
    RequestRefused,
    Retry,
    RunAlreadyLive,
    ServerError,
    ServiceUnreachable,
    VersionMismatch,
)
from antrum.client.calls import get, one
from antrum.client.errors import refusal_sentence

FAST = Retry(attempts=3, first_s=0.0, max_s=0.0)
STATUS = {"api_version": API_VERSION}


def client(handler: Callable[[httpx.Request], httpx.Response], **kw: Any) -> Client:
    http = httpx.Client(base_url="http://lab", transport=httpx.MockTransport(handler))
    return Client("http://lab", http=http, retry=FAST, check_version=False, **kw)


def answering(status: int, body: Any, seen: list[httpx.Request] | None = None) -> Any:
    def handler(request: httpx.Request) -> httpx.Response:
        if seen is not None:
            seen.append(request)
        return httpx.Response(status, json=body)

    return handler


def test_a_refusal_reads_as_the_page_says_it() -> None:
    detail = [
        {"loc": ["body", "duration_s"], "msg": "Input should be greater than 0", "type": "x"},
        {
            "loc": ["body", "trajectory", "amplitude_m"],
            "msg": "must be in (0, 0.0312]",
            "type": "y",
        },
    ]
    with client(answering(422, {"detail": detail})) as lab, pytest.raises(RequestRefused) as info:
        lab.start(duration_s=-1)
    assert str(info.value) == (
        "duration_s: Input should be greater than 0; trajectory.amplitude_m: must be in (0, 0.0312]"
    )
    assert info.value.errors == detail and info.value.status == 422
    assert isinstance(info.value, ValueError)
    assert refusal_sentence([{"loc": ["query"], "msg": "t1: must be >= t0"}]) == "t1: must be >= t0"


@pytest.mark.parametrize(
    ("status", "kind", "builtin"),
    [(404, NotFound, LookupError), (409, Conflict, RuntimeError),
     (401, AuthFailed, PermissionError), (403, AuthFailed, PermissionError),
     (500, ServerError, RuntimeError)],
)  # fmt: skip
def test_each_answer_has_its_exception(status: int, kind: type, builtin: type) -> None:
    lab = client(answering(status, {"detail": "run 7 says no"}))
    with lab, pytest.raises(kind) as info:
        lab.run(7)
    assert isinstance(info.value, builtin) and "run 7 says no" in str(info.value)
    assert "GET /api/runs/7" in str(info.value)


def test_a_conflict_on_start_is_a_run_already_live() -> None:
    with client(answering(409, {"detail": "run 3 is live"})) as lab:
        with pytest.raises(RunAlreadyLive, match="run 3 is live"):
            lab.start(duration_s=1)
        with pytest.raises(Conflict) as info:
            lab.estop()
        assert not isinstance(info.value, RunAlreadyLive)


def test_a_read_is_sent_again_after_a_503_and_a_lost_answer() -> None:
    seen: list[int] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(1)
        if len(seen) == 1:
            return httpx.Response(503, json={"detail": "worker restarting"})
        if len(seen) == 2:
            raise httpx.ReadError("connection reset", request=request)
        return httpx.Response(200, json={"status": "ok"})

    with client(handler) as lab:
        assert lab._run(one(get("/api/health"))) == {"status": "ok"}
    assert len(seen) == 3


def test_a_start_or_an_estop_that_may_have_been_applied_is_never_sent_again() -> None:
    for failure in (
        lambda r: (_ for _ in ()).throw(httpx.ReadError("reset", request=r)),
        lambda r: httpx.Response(503, json={"detail": "worker gone"}),
    ):
        seen: list[httpx.Request] = []

        def handler(
            request: httpx.Request, failure: Any = failure, seen: list[Any] = seen
        ) -> httpx.Response:
            seen.append(request)
            return failure(request)

        with client(handler) as lab:
            with pytest.raises((ServiceUnreachable, ServerError)):
                lab.start(duration_s=1)
            with pytest.raises((ServiceUnreachable, ServerError)):
                lab.estop()
        assert [r.method for r in seen] == ["POST", "POST"]


def test_a_request_that_never_left_is_sent_again_then_said_plainly() -> None:
    seen: list[httpx.Request] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        raise httpx.ConnectError("connection refused", request=request)

    with client(handler) as lab, pytest.raises(ServiceUnreachable) as info:
        lab.start(duration_s=1)
    assert len(seen) == FAST.attempts
    assert "no Antrum service answers at http://lab" in str(info.value)
    assert isinstance(info.value, ConnectionError)


def test_the_version_is_checked_once_and_said_plainly() -> None:
    seen: list[httpx.Request] = []
    http = httpx.Client(
        base_url="http://lab",
        transport=httpx.MockTransport(answering(200, {"api_version": "0.9"}, seen)),
    )
    with Client("http://lab", http=http, retry=FAST) as lab:
        with pytest.warns(VersionMismatch, match="server speaks API 0.9, this client API"):
            lab._run(one(get("/api/health")))
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            lab._run(one(get("/api/health")))
        assert not lab.version().matches
    assert [r.url.path for r in seen].count("/api/status") == 2  # the check, then version()
    old = httpx.Client(base_url="http://lab", transport=httpx.MockTransport(answering(200, {})))
    with Client("http://lab", http=old) as lab:
        assert "reports no API version" in lab.version().sentence()


def test_the_url_and_token_come_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ANTRUM_URL", "http://lab.example:8123/")
    monkeypatch.setenv("ANTRUM_API_TOKEN", "s3cret")
    with Client(check_version=False) as lab:
        assert lab.url == "http://lab.example:8123"
        assert lab.transport.http.headers["Authorization"] == "Bearer s3cret"
    with Client("http://other", token="t", check_version=False) as lab:
        assert lab.url == "http://other" and lab.headers == {"Authorization": "Bearer t"}
