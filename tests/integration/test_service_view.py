"""Smoke test of the 3D view wiring: the service starts RingView on its port, reports its URL,
and feeds it a run (reset at the start, a push per batch) without errors."""

from __future__ import annotations

from typing import TYPE_CHECKING

import httpx
import pytest

if TYPE_CHECKING:
    from service_fixtures import ServiceFactory

pytest_plugins = ["service_fixtures"]


def test_viser_view_is_served_and_fed(service_factory: ServiceFactory) -> None:
    pytest.importorskip("backend.view.ring_view")
    from service_fixtures import free_port

    port = free_port()
    service = service_factory(env={"ANTRUM_VISER_PORT": str(port)})
    status = service.client.get("/api/status").json()
    assert status["viser_url"] == f"http://127.0.0.1:{port}"
    assert httpx.get(status["viser_url"], timeout=10).status_code == 200
    run = service.start_run(object="gelatin-irregular", duration_s=1.0, rate_hz=50.0, realtime=True)
    assert service.wait_run(run["id"])["status"] == "completed"
    log = service.log_path.read_text()
    assert "3D view" not in log, log[-2000:]  # neither "reset failed" nor "push failed"
