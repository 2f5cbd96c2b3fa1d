"""`antrum serve` as a new user starts it: from a folder with no data/, no .env and no
ANTRUM_* setting but the ports, and refused before start-up when a port is taken."""

from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from ctrl_c import default_sigint
from harness import free_port

#: The variables a fresh shell has none of: the ports come from the test, the rest default.
_CLEAN_ENV = {k: v for k, v in os.environ.items() if not k.startswith("ANTRUM_")}


def _serve(cwd: Path, *args: str, **env: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "backend.cli.main", "serve", *args],
        cwd=cwd,
        env={**_CLEAN_ENV, **env},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )


@pytest.fixture
def taken_port() -> Iterator[int]:
    """A port another program listens on."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        yield int(sock.getsockname()[1])


def test_a_fresh_folder_starts_with_the_default_database(tmp_path: Path) -> None:
    port, viser_port = free_port(), free_port()
    proc = _serve(tmp_path, ANTRUM_HTTP_PORT=str(port), ANTRUM_VISER_PORT=str(viser_port))
    try:
        deadline = time.monotonic() + 60
        status = None
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                status = httpx.get(f"http://127.0.0.1:{port}/api/status", timeout=5).json()
                if status.get("worker_alive"):
                    break
            except (httpx.HTTPError, ValueError):
                pass
            time.sleep(0.2)
        assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
        assert status is not None and status["worker_alive"], status
        page = httpx.get(f"http://127.0.0.1:{port}/", timeout=5)
        assert page.status_code == 200 and "<html" in page.text.lower()
        view = httpx.get(f"http://127.0.0.1:{viser_port}/", timeout=10)
        assert view.status_code == 200
        assert (tmp_path / "data" / "antrum.db").is_file()
    finally:
        proc.terminate()
        proc.wait(20)


@pytest.mark.parametrize(
    ("which", "names"),
    [
        ("http", ("--port", "ANTRUM_HTTP_PORT", "make run PORT=")),
        ("viser", ("--viser-port", "ANTRUM_VISER_PORT", "make run VISER_PORT=")),
    ],
)
def test_a_taken_port_is_refused_before_start_up(
    tmp_path: Path, taken_port: int, which: str, names: tuple[str, ...]
) -> None:
    ports = {"http": free_port(), "viser": free_port()} | {which: taken_port}
    proc = _serve(tmp_path, "--port", str(ports["http"]), "--viser-port", str(ports["viser"]))
    out, _ = proc.communicate(timeout=30)
    text = out.decode()
    assert proc.returncode == 2, text
    assert f"port {taken_port} on 127.0.0.1 is already in use" in text
    for name in names:
        assert name in text
    assert not (tmp_path / "data").exists(), "refused before anything was made"


def test_a_second_server_on_the_same_database_is_refused(tmp_path: Path) -> None:
    """`make run PORT=...` twice in one clone: the second would take the first's live run for
    a dead server's and mark it interrupted."""
    from harness import Service

    first = Service(tmp_path / "antrum.db").start()
    try:
        run = first.start_run(object="none", duration_s=30.0, realtime=True)
        second = _serve(
            tmp_path,
            "--port",
            str(free_port()),
            "--viser-port",
            "0",
            "--database-url",
            f"sqlite:///{tmp_path / 'antrum.db'}",
        )
        out, _ = second.communicate(timeout=30)
        text = out.decode()
        assert second.returncode == 2, text
        assert "is in use by another antrum serve" in text and "--database-url" in text
        assert f"pid {first.proc.pid}" in text if first.proc else True
        assert first.client.get(f"/api/runs/{run['id']}").json()["status"] == "running"
        assert first.client.post(f"/api/runs/{run['id']}/stop").status_code == 200
    finally:
        first.stop()
    # once it has stopped, the database is free again
    again = Service(tmp_path / "antrum.db").start()
    again.stop()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_to_the_process_group_stops_the_server_cleanly(tmp_path: Path, sig: int) -> None:
    """Ctrl-C in the terminal of `make run` signals every process of its group, the worker
    too: the server stops it, no crash is reported and no worker is started again."""
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "backend.cli.main",
            "serve",
            "--port",
            str(port),
            "--viser-port",
            "0",
        ],
        cwd=tmp_path,
        env={**_CLEAN_ENV, "PYTHONUNBUFFERED": "1"},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
        preexec_fn=default_sigint,
    )
    client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=10)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if client.get("/api/status").json()["loop"].get("state") == "idle":
                    break
            except (httpx.HTTPError, ValueError, KeyError):
                pass
            time.sleep(0.2)
        run = client.post("/api/runs", json={"object": "none", "duration_s": 30}).json()
        time.sleep(1.0)
        os.killpg(proc.pid, sig)
        out, _ = proc.communicate(timeout=30)
    finally:
        client.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    text = out.decode()
    assert "worker process died" not in text, text[-3000:]
    assert "Traceback" not in text, text[-3000:]
    with sqlite3.connect(tmp_path / "data" / "antrum.db") as conn:
        (status,) = conn.execute("SELECT status FROM run WHERE id = ?", (run["id"],)).fetchone()
    assert status != "running", status
