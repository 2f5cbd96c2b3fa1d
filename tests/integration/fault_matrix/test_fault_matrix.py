"""The fault matrix: each fault of issue 9 against the real server and worker on a temporary
database, with an emergency stop during the fault. Every test checks that the e-stop was
answered and the vent applied in time (100 ms with a live worker, 1.1 s with a hung one), that
the estop event is stored once the database takes writes, that every sample produced is kept
or its loss recorded, and what the run's final status says; and adds its row to the table
(conftest.py) printed at the end of the session and written to test-output/fault_matrix.md.
A row for each suspension's condition (issue 24): the run held, then e-stopped while held,
which is final (aborted, never resumed).

Full disk: a 6 MB tmpfs (we are root in CI and here; without root the test is skipped, and
says so). Read-only files: `chattr +i` on the database, -wal and -shm (file modes do not stop
root; the immutable flag does, even through files already open; on -shm it used to kill the
server with SIGBUS when SQLite wrote into its mapping).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from harness import Readers, Service, ServiceFactory

# Alone (make test runs it after the parallel part): the e-stop bounds are wall time (100 ms
# with a live worker, 1.1 s with a hung one), and the table is gathered in this process.
pytestmark = pytest.mark.alone


RATE_HZ = 50.0
JSON = {"Content-Type": "application/json"}
REALTIME = dict(object="gelatin-round", mode="custom", rate_hz=RATE_HZ, realtime=True)
ALIVE_BOUND_MS = 100.0
HUNG_BOUND_MS = 1100.0

LOCKER = """
import sqlite3, sys, time
conn = sqlite3.connect(sys.argv[1], isolation_level=None, timeout=30)
conn.execute("BEGIN IMMEDIATE")
print("locked", flush=True)
time.sleep(float(sys.argv[2]))
conn.execute("ROLLBACK")
"""


def estop(service: Service) -> tuple[float, dict[str, Any]]:
    """POST /api/estop: (client-side answer time in ms, body)."""
    t0 = time.perf_counter()
    response = service.client.post("/api/estop", timeout=10.0)
    answered_ms = (time.perf_counter() - t0) * 1e3
    assert response.status_code == 200, response.text
    return answered_ms, dict(response.json())


def stored_steps(service: Service, run_id: int) -> int:
    """Whole steps stored, checked contiguous from 0 (a gap would show as max + 1 > count)."""
    with service.db() as conn:
        blocks = conn.execute(
            "SELECT start_step, n_steps FROM sample_block WHERE run_id = ? ORDER BY start_step",
            (run_id,),
        ).fetchall()
    steps = [s for start, n in blocks for s in range(start, start + n)]
    assert len(set(steps)) == len(steps), "a step stored twice"
    n = len(steps)
    assert n == 0 or max(steps) == n - 1
    return n


def produced_steps(service: Service, run_id: int) -> int | None:
    last = service.client.get("/api/status").json()["loop"].get("last_run") or {}
    return int(last["steps"]) if last.get("run_id") == run_id else None


def fill_row(
    row: dict[str, Any], fault: str, answered_ms: float, body: dict[str, Any], run: dict[str, Any],
    kept: int, produced: int | str | None, notes: str = "",
) -> None:  # fmt: skip
    row.update(
        {
            "fault": fault,
            "e-stop answered (ms)": f"{answered_ms:.1f}",
            "vent applied (ms)": f"{body['elapsed_ms']:.1f}",
            "outcome": body["outcome"],
            "samples kept / produced": f"{kept} / {produced}",
            "final status": run["status"]
            + (" (data incomplete)" if run["data_incomplete"] else ""),
            "notes": notes,
        }
    )


def assert_vented_alive(answered_ms: float, body: dict[str, Any], outcome: str = "vented") -> None:
    """The worker answered in time with `outcome`: "vented" when a run was live, "no_rig" for a
    new worker with no run or one whose run the writer aborted (the abort closed the rig);
    vent_confirmed is true only when it vented."""
    assert body["outcome"] == outcome and body["worker_killed"] is False, body
    assert body["vent_confirmed"] is (outcome == "vented"), body
    assert body["elapsed_ms"] < ALIVE_BOUND_MS and answered_ms < ALIVE_BOUND_MS, body


def assert_vented_hung(answered_ms: float, body: dict[str, Any]) -> None:
    assert body["vent_confirmed"] is False and body["worker_killed"] is True, body
    assert body["elapsed_ms"] < HUNG_BOUND_MS and answered_ms < HUNG_BOUND_MS, body
    assert "killed" in body["message"]


def next_run_completes(service: Service) -> None:
    run = service.start_run(object="none", duration_s=1.0, realtime=False)
    assert service.wait_run(run["id"], timeout_s=30)["status"] == "completed"


def test_database_write_lock_held_by_another_process(
    service_factory: ServiceFactory, matrix_row: dict[str, Any]
) -> None:
    service = service_factory()
    run = service.start_run(**REALTIME, duration_s=30.0)
    service.wait_steps(run["id"], 25)
    locker = subprocess.Popen(
        [sys.executable, "-c", LOCKER, str(service.db_path), "4"], stdout=subprocess.PIPE
    )
    assert locker.stdout is not None and locker.stdout.readline().strip() == b"locked"
    time.sleep(1.5)  # the writer meets the lock (1 s busy timeout) and journals
    assert service.client.get("/api/status").json()["writer"]["state"] == "journaling"
    answered_ms, body = estop(service)
    assert_vented_alive(answered_ms, body)
    assert body["aborted_run_id"] == run["id"]
    locker.wait(10)
    ended = service.wait_run(run["id"], timeout_s=20)
    kept, produced = stored_steps(service, run["id"]), produced_steps(service, run["id"])
    fill_row(matrix_row, "SQLite write lock held 4 s by another process", answered_ms, body,
             ended, kept, produced, "journaled, replayed after the lock")  # fmt: skip
    assert ended["status"] == "aborted" and "emergency stop" in ended["reason"]
    assert kept == produced and not ended["data_incomplete"]
    assert len(service.events(run["id"], "estop", at_least=1)) == 1
    next_run_completes(service)


@pytest.fixture
def small_tmpfs() -> Iterator[Path]:
    if os.geteuid() != 0:
        pytest.skip("the full-disk fault mounts a tmpfs: needs root")
    folder = Path(tempfile.mkdtemp(prefix="antrum-full-"))
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=6m", "tmpfs", str(folder)])
    if mounted.returncode != 0:
        pytest.skip("mount -t tmpfs is not permitted here")
    yield folder
    subprocess.run(["umount", "-l", str(folder)])
    shutil.rmtree(folder, ignore_errors=True)


def fill_disk(folder: Path) -> Path:
    """Fill the tmpfs to its last byte. Unbuffered: a buffered file kept the part of its last
    write the disk refused and raised ENOSPC again when closed, outside the suppress (whenever
    the free space was not a multiple of the 64 KiB written)."""
    filler = folder / "filler"
    with filler.open("wb", buffering=0) as f, contextlib.suppress(OSError):
        while True:
            f.write(b"\0" * 65536)
    return filler


def test_full_disk(small_tmpfs: Path, matrix_row: dict[str, Any]) -> None:
    service = Service(small_tmpfs / "antrum.db").start()
    try:
        run = service.start_run(**REALTIME, duration_s=30.0)
        service.wait_steps(run["id"], 25)
        filler = fill_disk(small_tmpfs)
        service.wait_worker_ready()  # neither database nor journal keeps a batch: run aborted
        answered_ms, body = estop(service)  # while the disk is still full
        assert_vented_alive(answered_ms, body, "no_rig")  # the abort closed (vented) the rig
        # the stored row still says running; the API says what happened, and that it waits
        while_full = service.client.get(f"/api/runs/{run['id']}").json()
        assert while_full["status"] == "aborted", while_full
        assert "could not be stored" in while_full["reason"], while_full
        assert "not stored yet" in while_full["reason"], while_full
        listed = service.client.get("/api/runs").json()["data"]
        assert next(r for r in listed if r["id"] == run["id"])["status"] == "aborted"
        filler.unlink()  # space again: what waited in memory is stored
        ended = service.wait_run(run["id"], timeout_s=20)
        kept, produced = stored_steps(service, run["id"]), produced_steps(service, run["id"])
        (gap,) = service.events(run["id"], "gap")
        fill_row(matrix_row, "full disk (6 MB tmpfs filled), e-stop while full", answered_ms,
                 body, ended, kept, produced, "run aborted by the writer; gap event "
                 f"'{gap['message'][:24]}...'")  # fmt: skip
        assert ended["status"] == "aborted" and "could not be stored" in ended["reason"]
        assert ended["data_incomplete"] and produced is not None and kept < produced
        assert gap["data"]["first_step"] >= kept - 1 and "journal" in gap["data"]["reason"]
        assert len(service.events(None, "estop", at_least=1)) == 1  # of no run: it had ended
        next_run_completes(service)
    finally:
        service.stop()
        service.client.close()


def chattr(flag: str, paths: list[Path]) -> None:
    result = subprocess.run(["chattr", flag, *map(str, paths)], capture_output=True, text=True)
    if result.returncode != 0:
        pytest.skip(f"chattr {flag} is not supported here: {result.stderr.strip()}")


def test_read_only_database_files(
    service_factory: ServiceFactory, matrix_row: dict[str, Any]
) -> None:
    service = service_factory()
    run = service.start_run(**REALTIME, duration_s=30.0)
    service.wait_steps(run["id"], 25)
    files = [service.db_path.with_name(service.db_path.name + s) for s in ("", "-wal", "-shm")]
    chattr("+i", files)
    try:
        time.sleep(1.5)
        status = service.client.get("/api/status").json()["writer"]
        answered_ms, body = estop(service)
        refused = service.client.post("/api/runs", json={"object": "none", "duration_s": 1.0})
    finally:
        chattr("-i", files)
    assert_vented_alive(answered_ms, body)
    assert status["state"] == "journaling", status
    assert refused.status_code == 503 and "refused" in refused.json()["detail"]
    ended = service.wait_run(run["id"], timeout_s=20)
    kept, produced = stored_steps(service, run["id"]), produced_steps(service, run["id"])
    fill_row(matrix_row, "read-only database, -wal and -shm (chattr +i, 1.5 s)", answered_ms,
             body, ended, kept, produced,
             f"{status['journaled']} records journaled, replayed")  # fmt: skip
    assert ended["status"] == "aborted" and kept == produced and not ended["data_incomplete"]
    assert len(service.events(run["id"], "estop", at_least=1)) == 1
    next_run_completes(service)


@pytest.mark.parametrize("readers", [16, 64])
def test_concurrent_sample_reads(
    service_factory: ServiceFactory, matrix_row: dict[str, Any], readers: int
) -> None:
    """The readers run in a process of their own (as other browsers would), so the e-stop's
    answer time is the server's, not this process's threads parsing large responses. 64 are
    more than the server's 40 request threads: the e-stop must not wait for one."""
    service = service_factory()
    big = service.start_run(object="gelatin-round", duration_s=120.0, rate_hz=100.0,
                            realtime=False)  # fmt: skip
    service.wait_run(big["id"], timeout_s=60)
    run = service.start_run(**REALTIME, duration_s=30.0)
    service.wait_steps(run["id"], 25)
    reading = Readers(service.url, f"/api/runs/{big['id']}/samples?points=1200", 4.0, readers)
    time.sleep(1.5)  # all are in flight
    answered_ms, body = estop(service)
    codes = reading.codes()
    ended = service.wait_run(run["id"], timeout_s=20)
    kept, produced = stored_steps(service, run["id"]), produced_steps(service, run["id"])
    fault = f"{readers} concurrent sample reads of a 12 000-step run"
    fill_row(matrix_row, fault, answered_ms, body, ended, kept, produced,
             f"{len(codes)} reads, codes {sorted(set(codes))}")  # fmt: skip
    assert_vented_alive(answered_ms, body)
    assert codes and set(codes) == {200}
    assert ended["status"] == "aborted" and kept == produced
    assert len(service.events(run["id"], "estop", at_least=1)) == 1


def stopped_worker_estop(service: Service, row: dict[str, Any], fault: str, gain_puts: int) -> None:
    run = service.start_run(**REALTIME, duration_s=30.0)
    service.wait_steps(run["id"], 25)
    pid = service.client.get("/api/status").json()["worker_pid"]
    os.kill(pid, signal.SIGSTOP)
    put_ms: list[float] = []
    codes: list[int] = []
    if gain_puts:
        body = {"mass_kg": 10.0, "damping_n_s_per_m": 140.0, "stiffness_n_per_m": 1000.0}

        def drag(n: int) -> None:
            with httpx.Client(base_url=service.url, timeout=30.0) as client:
                for i in range(n):
                    t0 = time.perf_counter()
                    r = client.put(f"/api/runs/{run['id']}/admittance",
                                   json={**body, "stiffness_n_per_m": 500.0 + i})  # fmt: skip
                    put_ms.append((time.perf_counter() - t0) * 1e3)
                    codes.append(r.status_code)

        threads = [threading.Thread(target=drag, args=(gain_puts // 8,)) for _ in range(8)]
        for th in threads:
            th.start()
        for th in threads:
            th.join(60)
    answered_ms, estop_body = estop(service)
    ended = service.wait_run(run["id"], timeout_s=20)
    kept = stored_steps(service, run["id"])
    notes = "worker SIGKILLed after no ack"
    if gain_puts:
        notes += f"; {len(codes)} PUTs {sorted(set(codes))}, max {max(put_ms):.0f} ms"
    fill_row(row, fault, answered_ms, estop_body, ended, kept, "? (worker killed)", notes)
    assert_vented_hung(answered_ms, estop_body)
    assert ended["status"] == "aborted" and "killed" in ended["reason"]
    assert len(service.events(run["id"], "estop", at_least=1)) == 1
    if gain_puts:
        assert set(codes) == {200} and max(put_ms) < 2000
    next_run_completes(service)


def test_stopped_worker_and_400_gain_puts(
    service_factory: ServiceFactory, matrix_row: dict[str, Any]
) -> None:
    service = service_factory()
    stopped_worker_estop(service, matrix_row, "SIGSTOPped worker + 400 gain PUTs", 400)


def test_stopped_worker(service_factory: ServiceFactory, matrix_row: dict[str, Any]) -> None:
    service = service_factory()
    stopped_worker_estop(service, matrix_row, "SIGSTOPped worker", 0)


def test_killed_worker(service_factory: ServiceFactory, matrix_row: dict[str, Any]) -> None:
    service = service_factory()
    run = service.start_run(**REALTIME, duration_s=30.0)
    service.wait_steps(run["id"], 25)
    os.kill(service.client.get("/api/status").json()["worker_pid"], signal.SIGKILL)
    ended = service.wait_run(run["id"], timeout_s=10)
    service.wait_worker_ready()
    answered_ms, body = estop(service)  # reaches the replacement worker
    kept = stored_steps(service, run["id"])
    fill_row(matrix_row, "worker SIGKILLed mid-run, then e-stop", answered_ms, body, ended, kept,
             ">= 25 (worker gone)", "run failed; the new worker answers (no rig open)")  # fmt: skip
    assert_vented_alive(answered_ms, body, "no_rig")
    assert ended["status"] == "failed" and kept == ended["n_samples"] >= 25
    next_run_completes(service)


def test_killed_server(service_factory: ServiceFactory, matrix_row: dict[str, Any]) -> None:
    service = service_factory()
    run = service.start_run(**REALTIME, duration_s=30.0)
    service.wait_steps(run["id"], 60)
    time.sleep(0.2)
    service.kill()
    committed = stored_steps(service, run["id"])
    restarted = service_factory()
    ended = restarted.client.get(f"/api/runs/{run['id']}").json()
    restarted.wait_worker_ready()
    answered_ms, body = estop(restarted)
    fill_row(matrix_row, "server SIGKILLed mid-run, restarted", answered_ms, body, ended,
             stored_steps(restarted, run["id"]), f">= {committed} (server gone)",
             "interrupted, metrics computed at restart")  # fmt: skip
    assert_vented_alive(answered_ms, body, "no_rig")
    assert ended["status"] == "interrupted" and ended["n_samples"] == committed
    assert ended["metrics"] is not None  # computed from the stored samples at the next start
    next_run_completes(restarted)


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


#: The heavy requests, from a process of their own (other computers' clients: their bodies are
#: built and sent without this process's GIL, at nice 10 so that on this 2-core machine they do
#: not take the server's CPU): three CSV uploads at the upload limit and two 80 MB JSON bodies.
_HEAVY = """
import os, sys, threading, httpx
url, limit = sys.argv[1], int(sys.argv[2])
os.nice(10)
row = b"12.345678,0.0123456\\n"
csv = b"delta_mm,force_n\\n" + row * ((limit - 4000) // len(row))
floats = b"[" + b"1.0," * 20_000_000 + b"1.0]"
clients = [httpx.Client(base_url=url, timeout=120.0) for _ in range(5)]
codes = []
def upload(client, i):
    try:
        files = {"file": (f"big{i}.csv", csv, "text/csv")}
        codes.append(str(client.post("/api/calibrations", data={"name": f"big {i}"},
                                     files=files).status_code))
    except httpx.HTTPError as exc:  # cut off when the server stops
        codes.append(type(exc).__name__)
def oversized(client):
    try:
        codes.append(str(client.post("/api/runs", content=floats,
                                     headers={"Content-Type": "application/json"}).status_code))
    except httpx.HTTPError as exc:  # the server answered 413 and closed mid-body
        codes.append(type(exc).__name__)
threads = [threading.Thread(target=upload, args=(clients[i], i)) for i in range(3)]
threads += [threading.Thread(target=oversized, args=(clients[3 + i],)) for i in range(2)]
print("sending", flush=True)
for th in threads: th.start()
for th in threads: th.join()
print(" ".join(codes), flush=True)
"""


def test_heavy_requests_in_flight(
    service_factory: ServiceFactory, matrix_row: dict[str, Any]
) -> None:
    """The worst each heavy route accepts, in flight at the e-stop: three calibration CSVs at
    the upload limit (their form, CSV and fit run in the twin's process) and two JSON bodies
    that declare 80 MB (refused 413 before they are read)."""
    service = service_factory()
    assert service.proc is not None
    limit = 10_000_000  # the default ANTRUM_UPLOAD_MAX_BYTES
    idle_mb = _rss_mb(service.proc.pid)
    run = service.start_run(**REALTIME, duration_s=30.0)
    service.wait_steps(run["id"], 25)
    heavy = subprocess.Popen([sys.executable, "-c", _HEAVY, service.url, str(limit)],
                             stdout=subprocess.PIPE, text=True)  # fmt: skip
    assert heavy.stdout is not None and heavy.stdout.readline().strip() == "sending"
    time.sleep(1.5)  # the bodies are in, the fits queued in the twin's process
    busy_mb = _rss_mb(service.proc.pid)
    answered_ms, body = estop(service)
    ended = service.wait_run(run["id"], timeout_s=20)
    kept, produced = stored_steps(service, run["id"]), produced_steps(service, run["id"])
    fill_row(matrix_row, "3 calibration CSVs of 10 MB fitting + 2 JSON bodies of 80 MB",
             answered_ms, body, ended, kept, produced,
             f"server RSS {idle_mb:.0f} MB idle, {busy_mb:.0f} MB with them in flight")  # fmt: skip
    assert_vented_alive(answered_ms, body)
    assert ended["status"] == "aborted" and kept == produced
    assert busy_mb < idle_mb + 200, (idle_mb, busy_mb)  # three bodies held, never 80 MB parsed
    service.stop()  # the fits are abandoned with the twin's process
    out, _ = heavy.communicate(timeout=60)
    codes = out.split()
    assert codes.count("413") + codes.count("WriteError") + codes.count("RemoteProtocolError") >= 2


#: Each suspension's condition made on the simulated rig (its scheduled faults, a soft limit a
#: round gelatin crosses, an operator's pause), and the run's suspension settings for it.
SUSPENSIONS: dict[str, tuple[str, dict[str, Any], dict[str, Any]]] = {
    "link_lost": ("serial link lost (simulated)", {"kind": "link_lost"}, {}),
    "sensor_fault": ("bellow 3's force sensor NaN", {"kind": "sensor_fault", "bellow": 2}, {}),
    "pressure_following": ("supply lost (pressure not following)", {"kind": "supply_lost"},
                           {"pressure_error_s": 0.5}),
    "soft_force": ("force above a soft limit (5 % of 5 N for 0.2 s)", {},
                   {"soft_force_fraction": 0.05, "soft_force_s": 0.2}),
    "paused": ("operator's pause", {}, {}),
}  # fmt: skip


@pytest.mark.parametrize("condition", list(SUSPENSIONS))
def test_an_estop_during_a_suspension_is_final(
    service: Service, matrix_row: dict[str, Any], condition: str
) -> None:
    """A run held by each suspension's condition is e-stopped while it is held: vented in time,
    aborted with the e-stop's reason, never resumed, every sample kept. (One server for the
    five: each leaves it idle, its next run completed.)"""
    what, fault, policy = SUSPENSIONS[condition]
    faults = [{**fault, "at_s": 2.0, "duration_s": 60.0}] if fault else []
    run = service.start_run(**REALTIME, duration_s=30.0, simulation={"faults": faults},
                            suspension={"resume_after_s": 2.0, **policy})  # fmt: skip
    service.wait_steps(run["id"], 25)
    if condition == "paused":
        assert service.post(f"/api/runs/{run['id']}/pause").status_code == 200
    deadline = time.monotonic() + 20
    while (service.get("/api/status")["loop"].get("suspension") or {}).get(
        "condition"
    ) != condition:
        assert time.monotonic() < deadline, f"no {condition} suspension"
        time.sleep(0.05)
    time.sleep(0.5)  # held a while (it would resume 2 s after it began)
    answered_ms, body = estop(service)
    ended = service.wait_run(run["id"], timeout_s=20)
    kept, produced = stored_steps(service, run["id"]), produced_steps(service, run["id"])
    fill_row(matrix_row, f"{what}: held, then e-stop", answered_ms, body, ended, kept, produced,
             f"suspended: {condition}; never resumed")  # fmt: skip
    assert_vented_alive(answered_ms, body)
    assert ended["status"] == "aborted" and "emergency stop" in ended["reason"], ended
    assert kept == produced
    (suspended,) = service.events(run["id"], "suspend", at_least=1)
    assert suspended["data"]["condition"] == condition
    time.sleep(1.7)  # past resume_after_s from the hold's start: nothing resumes an e-stopped run
    assert service.events(run["id"], "resume") == []
    assert len(service.events(run["id"], "estop", at_least=1)) == 1
    next_run_completes(service)
