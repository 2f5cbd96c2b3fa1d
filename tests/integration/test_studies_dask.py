"""A study on a real Dask cluster: `dask scheduler` and two `dask worker` processes on loopback,
`antrum study --scheduler` driving them, one worker killed mid-study. The study still completes,
with every point stored exactly once, and the points the dead worker had finished are the
same figures as the same points run again here."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from harness import free_port

from backend.studies.execute import PointTask, run_points

BIN = Path(sys.executable).parent
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
OBJECTS = ("gelatin-round", "gelatin-irregular", "balloon")
CANDIDATES = 16
N_POINTS = len(OBJECTS) * (1 + CANDIDATES)


def _start(args: list[str], log: Path) -> subprocess.Popen[bytes]:
    out = log.open("wb")
    return subprocess.Popen(args, env=ENV, stdout=out, stderr=subprocess.STDOUT)


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[tuple[str, list[subprocess.Popen[bytes]]]]:
    """A scheduler and two single-thread workers without nannies (a killed worker stays dead)."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = _start(
        [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
         "--no-dashboard"],
        tmp_path / "scheduler.log",
    )  # fmt: skip
    workers = [
        _start(
            [str(BIN / "dask"), "worker", address, "--nthreads", "1", "--no-nanny",
             "--no-dashboard", "--name", name, "--host", "127.0.0.1"],
            tmp_path / f"{name}.log",
        )
        for name in ("a", "b")
    ]  # fmt: skip
    try:
        yield address, workers
    finally:
        for proc in [*workers, scheduler]:
            _stop(proc)


def _count(db: Path, where: str) -> int:
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as conn:
            query = f"SELECT COUNT(*) FROM study_point WHERE {where}"
            return int(conn.execute(query).fetchone()[0])
    except sqlite3.OperationalError:  # not created yet
        return 0


def test_a_study_survives_a_worker_killed_mid_study(tmp_path: Path, cluster) -> None:
    address, (worker_a, worker_b) = cluster
    db = tmp_path / "study.db"
    cmd = [str(BIN / "antrum"), "study", "--scheduler", address, "--database-url",
           f"sqlite:///{db}", "--duration-s", "20", "--batch-points", "4", "--json",
           "--vary", f"stiffness_n_per_m=200:3000:{CANDIDATES}:log"]  # fmt: skip
    for name in OBJECTS:
        cmd += ["--object", name]
    study = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    a = f"worker LIKE '%:{worker_a.pid}'"
    deadline = time.monotonic() + 120
    while _count(db, a) < 4:  # worker a has finished a task and holds others
        assert study.poll() is None, study.stderr.read().decode() if study.stderr else ""
        assert time.monotonic() < deadline, "worker a finished no task"
        time.sleep(0.05)
    worker_a.send_signal(signal.SIGKILL)
    worker_a.wait(10)
    killed_at_done = _count(db, "status != 'pending'")
    out, err = study.communicate(timeout=240)
    assert study.returncode == 0, err.decode()[-3000:]
    summary = json.loads(out)
    assert summary["status"] == "completed"
    assert killed_at_done < N_POINTS, "the study had finished before the kill: nothing tested"

    with sqlite3.connect(db) as conn:
        rows = conn.execute(
            "SELECT point_index, status, worker, config, metrics FROM study_point ORDER BY 1"
        ).fetchall()
        n_done = conn.execute("SELECT n_done, n_points FROM study").fetchone()
    assert [r[0] for r in rows] == list(range(N_POINTS))  # every point, each once
    assert {r[1] for r in rows} == {"done"}
    assert n_done == (N_POINTS, N_POINTS)
    by_a = [r for r in rows if r[2].endswith(f":{worker_a.pid}")]
    by_b = [r for r in rows if r[2].endswith(f":{worker_b.pid}")]
    assert by_a and by_b and len(by_a) + len(by_b) == N_POINTS
    # what the dead worker finished is what these points compute here
    sample = by_a[:3] + by_b[-2:]
    again = run_points([PointTask(r[0], json.loads(r[3])) for r in sample])
    for row, outcome in zip(sample, again, strict=True):
        stored = json.loads(row[4])
        if row[0] >= len(OBJECTS):
            # candidates were scored at their baseline's threshold: compare what does not use it
            stored = {k: stored[k] for k in ("mean_force_n", "peak_force_n", "tracking_rms_m")}
        assert outcome.metrics is not None
        for name, value in stored.items():
            assert outcome.metrics[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name
