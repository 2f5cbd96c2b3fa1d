"""Faults against the real server: the worker killed mid-run, the server killed and restarted,
a force above the safety limit."""

from __future__ import annotations

import os
import signal
import time
from typing import TYPE_CHECKING

import numpy as np
import pytest

if TYPE_CHECKING:
    from harness import ServiceFactory

REALTIME = dict(object="gelatin-round", mode="custom", rate_hz=50.0, realtime=True)


def test_killed_worker_fails_the_run_keeps_its_samples_and_is_replaced(
    service_factory: ServiceFactory,
) -> None:
    service = service_factory()
    first_pid = service.client.get("/api/status").json()["worker_pid"]
    run = service.start_run(**REALTIME, duration_s=60.0)
    service.wait_steps(run["id"], 40)
    os.kill(first_pid, signal.SIGKILL)
    failed = service.wait_run(run["id"], timeout_s=10)
    assert failed["status"] == "failed"
    assert failed["reason"] == "worker process died (exit code -9)"
    stored = service.stored_samples(run["id"])
    assert failed["n_samples"] >= 40 and stored == 5 * failed["n_samples"]
    assert any(
        e["kind"] == "fault" for e in service.client.get(f"/api/runs/{run['id']}/events").json()
    )
    status = service.client.get("/api/status").json()
    assert status["worker_restarts"] == 1 and status["worker_pid"] != first_pid
    nxt = service.start_run(object="none", duration_s=2.0, realtime=False)
    done = service.wait_run(nxt["id"])
    assert done["status"] == "completed" and done["n_samples"] == 36


def test_an_estop_after_the_worker_died_says_it_had_died(
    service_factory: ServiceFactory,
) -> None:
    service = service_factory()
    pid = service.client.get("/api/status").json()["worker_pid"]
    run = service.start_run(**REALTIME, duration_s=60.0)
    service.wait_steps(run["id"], 20)
    os.kill(pid, signal.SIGKILL)
    body = service.client.post("/api/estop").json()
    # whichever the server saw first: the death (no worker) or an e-stop that met it
    assert body["outcome"] in ("worker_dead", "no_worker"), body
    assert body["worker_killed"] is False and body["vent_confirmed"] is False, body
    assert "did not confirm" not in body["message"], body
    if body["outcome"] == "worker_dead":
        assert "already exited (killed by signal 9)" in body["message"], body
    assert service.wait_run(run["id"], timeout_s=10)["status"] in ("failed", "aborted")


@pytest.mark.alone  # stall detection: late by the 2.5 s frozen, 0.1 s early at most
def test_a_frozen_worker_is_shown_stalled_and_its_stall_is_recorded(
    service_factory: ServiceFactory,
) -> None:
    service = service_factory()
    pid = service.client.get("/api/status").json()["worker_pid"]
    run = service.start_run(**REALTIME, duration_s=60.0)
    service.wait_steps(run["id"], 25)
    frozen_s = 2.5
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(frozen_s)
        status = service.client.get("/api/status").json()
    finally:
        os.kill(pid, signal.SIGCONT)
    assert status["state"] == "stalled" and status["loop"]["stalled_for_s"] >= 1.5, status
    (stall,) = service.events(run["id"], "stall", at_least=1)
    late_s, missed = stall["data"]["late_s"], stall["data"]["missed_steps"]
    assert frozen_s - 0.1 <= late_s < frozen_s + 2.0, stall
    assert missed == int(late_s * 50.0 + 1e-9), stall  # 50 Hz
    assert "stalled" in stall["message"] and stall["t_s"] > 0
    time.sleep(1.0)
    assert service.client.get("/api/status").json()["state"] == "running"
    assert service.client.post(f"/api/runs/{run['id']}/stop").status_code == 200
    ended = service.wait_run(run["id"])
    assert ended["status"] == "stopped"


def test_killed_server_leaves_an_interrupted_run_with_its_committed_samples(
    service_factory: ServiceFactory,
) -> None:
    service = service_factory()
    worker_pid = service.client.get("/api/status").json()["worker_pid"]
    run = service.start_run(**REALTIME, duration_s=60.0)
    service.wait_steps(run["id"], 60)
    time.sleep(0.2)  # let a few batches commit
    service.kill()
    committed = service.stored_samples(run["id"])
    assert committed > 0 and committed % 5 == 0  # whole steps only: one transaction per batch
    _wait_gone(worker_pid)  # the orphaned worker sees its pipe close, vents and exits
    restarted = service_factory()  # same database file
    assert restarted.db_path == service.db_path
    after = restarted.client.get(f"/api/runs/{run['id']}").json()
    assert after["status"] == "interrupted" and "server stopped" in after["reason"]
    assert after["n_samples"] * 5 == committed
    body = restarted.client.get(f"/api/runs/{run['id']}/samples").json()
    assert body["step"] == list(range(committed // 5))
    nxt = restarted.start_run(object="none", duration_s=1.0, realtime=False)
    assert restarted.wait_run(nxt["id"])["status"] == "completed"


def _wait_gone(pid: int, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    os.kill(pid, signal.SIGKILL)
    raise AssertionError(f"worker {pid} outlived its server by {timeout_s} s")


def test_force_above_the_limit_aborts_the_run_and_vents(service_factory: ServiceFactory) -> None:
    limit_n = 0.2
    service = service_factory(env={"ANTRUM_FORCE_LIMIT_N": str(limit_n)})
    run = service.start_run(object="gelatin-round", mode="custom", duration_s=30.0, realtime=False)
    ended = service.wait_run(run["id"])
    assert ended["status"] == "aborted"
    assert "above the safety limit" in ended["reason"] and "vented" in ended["reason"]
    assert ended["config"]["limits"]["force_limit_n"] == limit_n
    assert 0 < ended["n_samples"] < 30 * 18
    safety = [
        e
        for e in service.client.get(f"/api/runs/{run['id']}/events").json()
        if e["kind"] == "safety"
    ]
    assert len(safety) == 1 and safety[0]["t_s"] == pytest.approx(ended["n_samples"] / 18.0)
    force = np.array(service.client.get(f"/api/runs/{run['id']}/samples").json()["force_n"])
    assert force.max() <= limit_n  # the reading that crossed it stopped the loop before storing
    assert service.client.get("/api/status").json()["loop"]["state"] == "idle"
