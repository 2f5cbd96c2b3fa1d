"""The one server harness of the integration and browser tests: `antrum serve` in a subprocess
on a free port, with its real worker, on a temporary SQLite file (migrated by the app's own
`alembic upgrade head`), with or without its 3D view. The fixtures that start it are in
tests/conftest.py (`service`, `service_factory`) and tests/e2e/conftest.py (`server`)."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

from hardware.firmware.host.emulator import EmulatorProcess

REPO = Path(__file__).resolve().parents[2]
ENDED = ("completed", "stopped", "aborted", "failed", "interrupted")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Service:
    """One server process. `client` talks to it; `db()` opens its database read-only.

    Its environment is this process's without any `ANTRUM_*` variable (a developer's settings or
    .env must not leak in), then the database, the 3D view's port (none unless `viser`) and `env`.
    It is ready when /api/status says its worker is alive. It runs in a session of its own, so
    `stop` can end whatever it left behind (a worker of a crashed server)."""

    def __init__(
        self,
        db_path: Path,
        env: dict[str, str] | None = None,
        python: str = sys.executable,
        viser: bool = False,
    ) -> None:
        self.db_path = db_path
        #: The interpreter that runs `antrum serve` (a benchmark's baseline: another checkout's).
        self.python = python
        self.port = free_port()
        #: The 3D view's port, or None when the server runs without it.
        self.viser_port = free_port() if viser else None
        self.extra_env = env or {}
        self.proc: subprocess.Popen[bytes] | None = None
        self.log_path = db_path.with_suffix(f".{self.port}.log")
        self.host = self.extra_env.get("ANTRUM_HOST", "127.0.0.1")
        self.client = httpx.Client(base_url=f"http://{self.host}:{self.port}", timeout=30.0)
        token = self.extra_env.get("ANTRUM_API_TOKEN")
        #: What the fixture's own polls send (tests choose their headers themselves).
        self.auth = {"Authorization": f"Bearer {token}"} if token else {}

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def start(self, timeout_s: float = 60.0) -> Service:
        env = {k: v for k, v in os.environ.items() if not k.startswith("ANTRUM_")}
        env["ANTRUM_DATABASE_URL"] = f"sqlite:///{self.db_path}"
        env["ANTRUM_VISER_PORT"] = str(self.viser_port or 0)
        env.update(self.extra_env)
        # `python -m backend.cli`: the same command in a benchmark's baseline checkout
        cmd = [self.python, "-m", "backend.cli", "serve", "--port", str(self.port)]
        with self.log_path.open("ab") as log:
            self.proc = subprocess.Popen(
                cmd,
                cwd=self.db_path.parent,
                env=env,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited: {self.log_path.read_text()[-2000:]}")
            try:
                if self.client.get("/api/status", headers=self.auth).json()["worker_alive"]:
                    return self
            except (httpx.HTTPError, KeyError, ValueError):
                pass
            time.sleep(0.1)
        raise RuntimeError(f"server did not come up: {self.log_path.read_text()[-2000:]}")

    def kill(self) -> None:
        """SIGKILL the server (no shutdown, no flush)."""
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def stop(self) -> None:
        """SIGTERM (uvicorn's graceful shutdown, which stops the worker), then its session."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        if self.proc is not None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.proc.pid, signal.SIGKILL)  # a worker left behind

    def close(self) -> None:
        self.stop()
        self.client.close()

    def get(self, path: str, **params: Any) -> Any:
        """GET path's JSON (raises on an error status)."""
        response = self.client.get(path, params=params or None, headers=self.auth)
        response.raise_for_status()
        return response.json()

    def post(self, path: str, body: dict[str, Any] | None = None) -> httpx.Response:
        return self.client.post(path, json=body or {})

    def idle(self) -> bool:
        """No run is live (the server's own slot, from /api/status)."""
        return self.get("/api/status")["live_run_id"] is None

    def stop_live(self) -> None:
        """Leave the server idle for the next test (stop whatever is live and wait)."""
        live = self.get("/api/status")["live_run_id"]
        if live is not None:
            self.post(f"/api/runs/{live}/stop")
            self.wait_run(live)

    def db(self) -> sqlite3.Connection:
        return sqlite3.connect(f"file:{self.db_path}?mode=ro", uri=True, timeout=10)

    def count(self, table: str, where: str = "", args: tuple[Any, ...] = ()) -> int:
        with self.db() as conn:
            sql = f"SELECT COUNT(*) FROM {table} {where}"
            return int(conn.execute(sql, args).fetchone()[0])

    def stored_samples(self, run_id: int) -> int:
        """Bellow-samples of a run in its database (5 per stored step), read from the file."""
        where = "WHERE run_id = ?"
        with self.db() as conn:
            row = conn.execute(f"SELECT SUM(n_steps) FROM sample_block {where}", (run_id,))
            return 5 * int(row.fetchone()[0] or 0)

    def start_run(self, **body: Any) -> dict[str, Any]:
        response = self.client.post("/api/runs", json=body)
        assert response.status_code == 201, response.text
        return dict(response.json())

    def wait_run(self, run_id: int, timeout_s: float = 60.0) -> dict[str, Any]:
        """Poll until the run has ended, its end is stored (the API says how a run ended
        before the database has taken it, "not stored yet") and the live slot is free; returns
        it."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            run = self.client.get(f"/api/runs/{run_id}").json()
            stored = run["status"] in ENDED and "not stored yet" not in run["reason"]
            if stored and self.get("/api/status")["live_run_id"] != run_id:
                return dict(run)
            time.sleep(0.05)
        raise AssertionError(f"run {run_id} still {run['status']} after {timeout_s} s")

    def wait_study(self, study_id: int, timeout_s: float = 180.0) -> dict[str, Any]:
        """Poll until the study has ended (neither pending nor running); returns it."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            study = self.client.get(f"/api/studies/{study_id}").json()
            if study["status"] not in ("pending", "running"):
                return dict(study)
            time.sleep(0.25)
        raise AssertionError(f"study {study_id} still {study['status']} after {timeout_s} s")

    def events(self, run_id: int | None, kind: str, at_least: int = 0) -> list[dict[str, Any]]:
        """The run's events of one kind (run_id None: every run's and those of no run), once
        at least `at_least` are stored (5 s at most). An e-stop's event is stored after the
        e-stop answers, and may land after the run's end (the worker ends the run on its own
        thread as it vents): wait for it."""
        path = "/api/events" if run_id is None else f"/api/runs/{run_id}/events"
        deadline = time.monotonic() + 5.0
        while True:
            found = self.client.get(path, params={"kind": kind} if run_id is None else {}).json()
            mine = [event for event in found if event["kind"] == kind]
            if len(mine) >= at_least or time.monotonic() > deadline:
                return mine
            time.sleep(0.05)

    def wait_worker_ready(self, timeout_s: float = 30.0) -> None:
        """Until the worker (a new one, or a replacement) has reported its first idle status:
        it has finished starting and is serving."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            status = self.client.get("/api/status").json()
            if status["worker_alive"] and status["loop"].get("state") == "idle":
                return
            time.sleep(0.05)
        raise AssertionError("the worker did not report ready")

    def wait_steps(self, run_id: int, steps: int, timeout_s: float = 30.0) -> None:
        """Poll the worker status until the live run has done `steps` steps."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            loop = self.client.get("/api/status").json()["loop"]
            if loop.get("run_id") == run_id and loop.get("steps", 0) >= steps:
                return
            time.sleep(0.05)
        raise AssertionError(f"run {run_id} did not reach {steps} steps")


ServiceFactory = Callable[..., Service]
#: `start_emulator(*flags)`: an emulator on a pty for this test (stopped afterwards).
StartEmulator = Callable[..., EmulatorProcess]


_READERS = """
import sys, threading, time, httpx
url, path, seconds, readers = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
# every client is made before the reading starts: making one (its SSL context) costs about
# 24 ms of CPU, 1.5 s of it for 64 clients, and that is this machine's load, not the server's
clients = [httpx.Client(base_url=url, timeout=60.0) for _ in range(readers)]
codes, stop = [], time.monotonic() + seconds
def read(client):
    with client:
        while time.monotonic() < stop:
            codes.append(client.get(path).status_code)
threads = [threading.Thread(target=read, args=(client,)) for client in clients]
print("reading", flush=True)
for th in threads: th.start()
for th in threads: th.join()
print(" ".join(map(str, codes)), flush=True)
"""


class Readers:
    """`readers` clients GETting `path` over and over for `seconds`, in a process of their own
    (as other browsers would: their parsing does not share this process's GIL)."""

    def __init__(self, url: str, path: str, seconds: float, readers: int) -> None:
        args = [url, path, str(seconds), str(readers)]
        self.proc = subprocess.Popen([sys.executable, "-c", _READERS, *args],
                                     stdout=subprocess.PIPE, text=True)  # fmt: skip
        assert self.proc.stdout is not None and self.proc.stdout.readline().strip() == "reading"

    def codes(self, timeout_s: float = 120.0) -> list[int]:
        """Wait for the end; every answer's status code."""
        out, _ = self.proc.communicate(timeout=timeout_s)
        return [int(c) for c in out.split()]
