"""No foreign page can drive the rig: Host allow-list (DNS rebinding), Origin check on
mutating requests and the stream, declared content types only (no text/plain "simple"
requests), and with a token set, reads, the stream and the 3D view need it too."""

from __future__ import annotations

import json
import time
from typing import TYPE_CHECKING

import httpx
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

if TYPE_CHECKING:
    from harness import Service, ServiceFactory

TOKEN = "s3cret-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def estops(service: Service) -> int:
    return service.count("event", "WHERE kind = 'estop'")


def estops_behind_a_marker(service: Service, headers: dict[str, str] | None = None) -> int:
    """E-stop events once one more, accepted e-stop (the marker) is stored: the first estop
    event newer than every event before it with the marker's elapsed_ms. The writer stores an
    e-stop's event after the e-stop has answered (the vent path waits on no database), and
    stores events in order: an e-stop that had wrongly passed a refusal before the marker is
    stored by then too, and counts."""
    with service.db() as conn:
        newest = conn.execute("SELECT COALESCE(MAX(id), 0) FROM event").fetchone()[0]
    marker = service.client.post("/api/estop", json={}, headers=headers)
    assert marker.status_code == 200
    elapsed_ms = marker.json()["elapsed_ms"]
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        with service.db() as conn:
            found = "SELECT data FROM event WHERE kind = 'estop' AND id > ?"
            rows = conn.execute(found, (newest,)).fetchall()
        if any(json.loads(data)["elapsed_ms"] == elapsed_ms for (data,) in rows):
            return estops(service)
        time.sleep(0.02)
    raise AssertionError(f"the marker e-stop ({elapsed_ms} ms) was not stored in 10 s")


def test_foreign_host_header_is_refused(service: Service) -> None:
    evil = service.client.delete("/api/runs/1", headers={"Host": "evil.example"})
    assert evil.status_code == 400 and "evil.example" in evil.json()["detail"]
    assert service.client.get("/api/runs", headers={"Host": "evil.example:80"}).status_code == 400
    for ok in (f"localhost:{service.port}", f"127.0.0.1:{service.port}", "localhost"):
        assert service.client.get("/api/health", headers={"Host": ok}).status_code == 200


def test_allowed_hosts_setting_adds_a_name(service_factory: ServiceFactory) -> None:
    service = service_factory(env={"ANTRUM_ALLOWED_HOSTS": '["lab-pc.local"]'})
    assert service.client.get("/api/runs", headers={"Host": "lab-pc.local"}).status_code == 200
    assert service.client.get("/api/runs", headers={"Host": "other.local"}).status_code == 400


def test_cross_origin_mutations_and_stream_are_refused(service: Service) -> None:
    before = estops(service)
    foreign = service.client.post(
        "/api/estop", headers={"Origin": "http://evil.example", "Content-Type": "application/json"},
        content=b"{}",
    )  # fmt: skip
    assert foreign.status_code == 403 and "evil.example" in foreign.json()["detail"]
    # refused before the route; the same origin's e-stop (the marker) is taken
    assert estops_behind_a_marker(service, headers={"Origin": service.url}) == before + 1
    ws_url = service.url.replace("http", "ws") + "/api/stream"
    with pytest.raises(InvalidStatus):
        connect(ws_url, origin="http://evil.example", open_timeout=5)  # type: ignore[arg-type]
    with connect(ws_url, origin=service.url, open_timeout=5):  # type: ignore[arg-type]
        pass


@pytest.mark.parametrize(
    ("method", "path", "content_type"),
    [
        ("post", "/api/estop", "text/plain"),
        ("post", "/api/runs/1/stop", "text/plain"),
        ("post", "/api/runs", "application/x-www-form-urlencoded"),
        ("post", "/api/calibrations", "text/plain"),
        ("put", "/api/runs/1/admittance", "text/plain"),
    ],
)
def test_undeclared_content_types_are_415(
    service: Service, method: str, path: str, content_type: str
) -> None:
    before, runs = estops(service), service.count("run")
    response = service.client.request(
        method, path, content=b'{"name": "x"}', headers={"Content-Type": content_type}
    )
    assert response.status_code == 415, response.text
    assert "application/json" in response.json()["detail"]
    assert service.count("run") == runs
    assert estops_behind_a_marker(service) == before + 1  # none reached the route


def test_with_a_token_reads_and_the_stream_need_it(service_factory: ServiceFactory) -> None:
    service = service_factory(env={"ANTRUM_API_TOKEN": TOKEN})
    for path in ("/api/runs", "/api/status", "/api/calibrations", "/api/events", "/api/runs/1"):
        assert service.client.get(path).status_code == 401, path
        assert service.client.get(path, headers={"Authorization": "Bearer nope"}).status_code == 401
    assert service.client.get("/api/runs", headers=AUTH).status_code == 200
    # the status shows the service's settings as they are, never the token or the database URL
    status = service.client.get("/api/status", headers=AUTH)
    settings = status.json()["settings"]
    assert settings["auth"] is True and settings["rate_hz"] > 0 and "stream_hz" in settings
    assert "api_token" not in settings and "database_url" not in settings
    assert TOKEN not in status.text
    assert service.client.get("/api/health").status_code == 200  # liveness stays open
    assert service.client.get("/").status_code == 200  # the page itself asks for the token
    ws_url = service.url.replace("http", "ws") + "/api/stream"
    with pytest.raises(InvalidStatus):
        connect(ws_url, open_timeout=5)
    with pytest.raises(InvalidStatus):
        connect(ws_url + "?token=nope", open_timeout=5)
    with connect(ws_url + f"?token={TOKEN}", open_timeout=5) as ws:
        assert ws.recv(timeout=5)  # status messages flow
    with connect(ws_url, additional_headers=AUTH, open_timeout=5):
        pass
    # a GET that carries it too (the guard does not take it there): answered 401, logged redacted
    service.client.get(f"/api/runs?token={TOKEN}")
    time.sleep(0.5)  # the log is written by the server's own handler
    log = service.log_path.read_text()
    assert "/api/stream?token=[redacted]" in log and "/api/runs?token=[redacted]" in log, log
    assert TOKEN not in log and "nope" not in log, "a token reached the server's log"


def test_open_reads_on_loopback_keeps_gets_open_only(service_factory: ServiceFactory) -> None:
    env = {"ANTRUM_API_TOKEN": TOKEN, "ANTRUM_OPEN_READS_ON_LOOPBACK": "true"}
    service = service_factory(env=env)
    assert service.client.get("/api/runs").status_code == 200
    assert service.client.post("/api/estop", json={}).status_code == 401
    assert service.client.post("/api/estop", json={}, headers=AUTH).status_code == 200


def test_with_a_token_the_3d_view_binds_to_loopback_only(service_factory: ServiceFactory) -> None:
    pytest.importorskip("backend.view.ring_view")
    from harness import free_port

    port = free_port()
    env = {"ANTRUM_API_TOKEN": TOKEN, "ANTRUM_HOST": "127.0.0.2", "ANTRUM_VISER_PORT": str(port)}
    service = service_factory(env=env)
    status = service.client.get("/api/status", headers=AUTH).json()
    assert status["viser_url"] == f"http://127.0.0.1:{port}"  # not the service's 127.0.0.2
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"http://127.0.0.2:{port}", timeout=5)
    assert httpx.get(status["viser_url"], timeout=10).status_code == 200


def test_an_allowed_origin_reads_an_exports_name_and_status(
    service_factory: ServiceFactory,
) -> None:
    origin = "http://lab-notebook.example"
    service = service_factory(env={"ANTRUM_CORS_ORIGINS": f'["{origin}"]'})
    response = service.client.get("/api/runs", headers={"Origin": origin})
    assert response.status_code == 200
    assert response.headers["access-control-allow-origin"] == origin
    exposed = {
        h.strip().lower() for h in response.headers["access-control-expose-headers"].split(",")
    }
    assert {"content-disposition", "x-antrum-run-status"} <= exposed
