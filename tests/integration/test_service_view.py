"""Smoke test of the 3D view wiring: the service starts RingView on its port, reports its URL,
and feeds it a run (reset at the start, a push per batch) without errors."""

from __future__ import annotations

from typing import TYPE_CHECKING

import httpx
import pytest

if TYPE_CHECKING:
    from harness import ServiceFactory


def test_viser_view_is_served_and_fed(service_factory: ServiceFactory) -> None:
    pytest.importorskip("backend.view.ring_view")
    from harness import free_port

    port = free_port()
    service = service_factory(env={"ANTRUM_VISER_PORT": str(port)})
    status = service.client.get("/api/status").json()
    assert status["viser_url"] == f"http://127.0.0.1:{port}"
    assert httpx.get(status["viser_url"], timeout=10).status_code == 200
    run = service.start_run(object="gelatin-irregular", duration_s=1.0, rate_hz=50.0, realtime=True)
    assert service.wait_run(run["id"])["status"] == "completed"
    log = service.log_path.read_text()
    assert "3D view" not in log, log[-2000:]  # neither "reset failed" nor "push failed"


def test_the_view_refuses_a_foreign_host_and_origin(service_factory: ServiceFactory) -> None:
    from harness import free_port
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    port = free_port()
    service = service_factory(env={"ANTRUM_VISER_PORT": str(port)})
    view = f"http://127.0.0.1:{port}"
    assert httpx.get(view, timeout=10).status_code == 200  # no Origin: a person's browser tab
    own = {"Origin": view}
    page = {"Origin": service.url}  # the dashboard that embeds it
    assert httpx.get(view, headers=own, timeout=10).status_code == 200
    assert httpx.get(view, headers=page, timeout=10).status_code == 200
    rebound = httpx.get(view, headers={"Host": f"evil.example:{port}"}, timeout=10)
    assert rebound.status_code == 400 and "evil.example" in rebound.text
    foreign = httpx.get(view, headers={"Origin": "http://evil.example"}, timeout=10)
    assert foreign.status_code == 403
    other_port = httpx.get(view, headers={"Origin": "http://127.0.0.1:1"}, timeout=10)
    assert other_port.status_code == 403
    ws = f"ws://127.0.0.1:{port}"
    with pytest.raises(InvalidStatus) as refused:
        connect(ws, origin="http://evil.example", subprotocols=["viser-v1"], open_timeout=5)
    assert refused.value.response.status_code == 403
    with pytest.raises(InvalidStatus):
        connect(ws, additional_headers={"Host": "evil.example"}, open_timeout=5)
    # the view's own page opens its WebSocket (any viser protocol version it offers)
    with connect(ws, origin=view, subprotocols=["viser-v1"], open_timeout=5) as accepted:
        assert accepted.protocol is not None
