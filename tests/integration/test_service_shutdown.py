"""A server stopped by SIGTERM leaves nothing behind, and its log holds what it is read for.

Found by a user's trial (issue 20): "There appear to be 12 leaked semaphore objects to clean up
at shutdown" (the twin pool's and the study point runs' process pools: the server's process
ends by the SIGTERM uvicorn raises again, which runs no exit handler), and 927 access-log lines
in 12 minutes of one open page (its polling)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from harness import ServiceFactory

STUDY = {
    "space": {"stiffness_n_per_m": {"values": [400.0, 1600.0]}},
    "objects": ["gelatin-round"],
    "base": {"duration_s": 20.0},
}


def children(pid: int) -> set[int]:
    """The processes `pid` started that are alive now (its worker, pools, resource tracker)."""
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        found |= {int(child) for child in (task / "children").read_text().split()}
    return found


def wait_gone(pids: set[int], timeout_s: float = 15.0) -> None:
    """Until every one has exited: the resource tracker writes its warning as it ends."""
    deadline = time.monotonic() + timeout_s
    while any(Path(f"/proc/{pid}").exists() for pid in pids):
        assert time.monotonic() < deadline, f"still running: {pids}"
        time.sleep(0.05)


def test_sigterm_leaves_no_semaphore_and_the_log_no_polling(
    service_factory: ServiceFactory,
) -> None:
    service = service_factory(db_name="shutdown.db")
    client = service.client
    for _ in range(5):  # the page's polling
        assert client.get("/api/status").status_code == 200
    run = service.start_run(object="gelatin-round", duration_s=2.0, realtime=False)
    assert service.wait_run(run["id"])["status"] == "completed"
    assert client.get("/api/runs/999999").status_code == 404
    assert client.get(f"/api/runs/{run['id']}/samples.csv").status_code == 200
    assert client.get("/api/profiles").status_code == 200  # starts the twin pool's process
    study = client.post("/api/studies", json=STUDY)
    assert study.status_code == 201, study.text
    assert service.wait_study(study.json()["id"])["status"] == "completed"
    point = client.post(f"/api/studies/{study.json()['id']}/points/1/run")  # the point pool
    assert point.status_code == 200, point.text

    assert service.proc is not None
    started = children(service.proc.pid)
    service.stop()  # SIGTERM
    wait_gone(started)
    log = service.log_path.read_text()
    assert "leaked semaphore" not in log and "resource_tracker" not in log, log[-3000:]
    assert "Application shutdown complete" in log
    # the polling is not logged; changes, refusals and downloads are
    assert '"GET /api/status HTTP/1.1" 200' not in log, log[-3000:]
    assert '"POST /api/runs HTTP/1.1" 201' in log
    assert '"GET /api/runs/999999 HTTP/1.1" 404' in log
    assert f'"GET /api/runs/{run["id"]}/samples.csv HTTP/1.1" 200' in log
    assert '"POST /api/studies HTTP/1.1" 201' in log
