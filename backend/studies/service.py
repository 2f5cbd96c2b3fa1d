"""The service's studies: each runs in a runner process of its own, started, stopped and resumed
here (never in the rig's worker, never on the server's event loop).

The runner (backend.studies.runner) starts at nice STUDY_NICE and its LocalCluster's worker
processes inherit it, so the rig's loop (SCHED_FIFO where permitted, else nice 0 or -5 for the
server) always comes first. It is told the server's pid and stops when the server is gone; a
study it leaves running is resumed by the next server's start-up. One study runs at a time: a
second would only share the same cores.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading

from sqlalchemy import Engine
from sqlmodel import Session

from backend.studies import store

log = logging.getLogger(__name__)
STOP_WAIT_S = 10.0


class StudyBusyError(RuntimeError):
    """409: a study is already running."""


class StudyService:
    """Runner processes of the service's studies."""

    def __init__(
        self, engine: Engine, database_url: str, scheduler: str | None, workers: int
    ) -> None:
        self.engine = engine
        self.database_url = database_url
        self.scheduler = scheduler
        self.workers = workers
        self._procs: dict[int, subprocess.Popen[bytes]] = {}
        self._lock = threading.Lock()

    def running(self) -> list[int]:
        """Studies whose runner process is alive."""
        with self._lock:
            return [i for i, p in self._procs.items() if p.poll() is None]

    def check_free(self) -> None:
        busy = self.running()
        if busy:
            raise StudyBusyError(
                f"study {busy[0]} is running: stop it (POST /api/studies/{busy[0]}/stop) or "
                "wait for it to finish before starting another"
            )

    def launch(self, study_id: int) -> None:
        """Start the runner of a stored study."""
        cmd = [sys.executable, "-m", "backend.studies.runner"]
        cmd += ["--database-url", self.database_url, "--study", str(study_id)]
        cmd += ["--workers", str(self.workers), "--parent", str(os.getpid())]
        if self.scheduler:
            cmd += ["--scheduler", self.scheduler]
        # A session of its own: a Ctrl-C meant for the server reaches the runner as the
        # server's SIGTERM (close), or the runner sees the server gone and stops.
        proc = subprocess.Popen(cmd, start_new_session=True)
        with self._lock:
            self._procs[study_id] = proc

    def resume(self) -> list[int]:
        """Start the runners of studies a previous server left pending or running."""
        with Session(self.engine) as session:
            ids = [s.id for s in store.live_studies(session, owner="service") if s.id is not None]
        for study_id in ids:
            self.launch(study_id)
        return ids

    def stop(self, study_id: int) -> bool:
        """Stop a study's runner (its pending points stay pending); False if none was running."""
        with self._lock:
            proc = self._procs.pop(study_id, None)
        if proc is None or proc.poll() is not None:
            return False
        _terminate(proc)
        return True

    def close(self) -> None:
        """Stop every runner; their studies stay `running` and resume at the next start."""
        with self._lock:
            procs = list(self._procs.values())
            self._procs.clear()
        for proc in procs:
            _terminate(proc)


def _terminate(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(STOP_WAIT_S)
    except subprocess.TimeoutExpired:
        log.warning("study runner %s did not stop in %s s: killed", proc.pid, STOP_WAIT_S)
        proc.kill()
        proc.wait(5)
