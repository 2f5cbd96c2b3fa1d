"""The Dask side of a study: a cluster to run on, the points cut into tasks, results as they come.

`open_cluster` connects to an existing scheduler (a lab cluster: `ANTRUM_DASK_SCHEDULER`,
`--scheduler`) or starts a `LocalCluster` of worker *processes* (one thread each, BLAS held to
one thread, so n workers use n cores and no more). A scheduler runs what any connected client
sends it, as the user its workers run as, so the LocalCluster speaks TLS with credentials made
for it alone (`Security.temporary()`: a CA and a certificate that live in this process and its
workers, never on disk) and refuses a client without them; a lab's scheduler is reached with
Dask's own TLS settings (`distributed.comm.tls.*`, e.g. `DASK_DISTRIBUTED__COMM__TLS__CA_FILE`,
`..._CLIENT__CERT`, `..._CLIENT__KEY`), which the study runner inherits. Neither address is
published: `ClusterInfo.label` names the kind of cluster and its workers only.

The LocalCluster's processes inherit the niceness of the process that starts it (the study
runner lowers its own first), and every task lowers its own thread again
(backend.studies.execute), so a study yields to the rig's loop on any worker.

`chunks` cuts points into tasks of points that can share one batched loop: grouped by what
decides loop.batch_loop.batch_key (rate, duration, controller, limits, simulated rig
options), at most `batch_points` a task, at most what fits MAX_BATCH_BYTES of recording, and
small enough that every worker gets about two tasks of a small study.

`run_tasks` submits them and hands each finished task's outcomes to a callback, checking
`should_stop` every second. A task whose worker dies is re-run elsewhere by the scheduler (up
to its allowed failures); its outcomes are only ever delivered once per completed task.
"""

from __future__ import annotations

import json
import logging
import math
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from backend.studies.execute import PointOutcome, PointTask, run_points
from hardware.rig import N_BELLOWS
from loop.closed_loop import SAMPLE_FIELDS

#: Recording memory one task may hold (every field of every bellow of every step, float64).
MAX_BATCH_BYTES = 256e6
#: One thread per worker for numpy's BLAS: the batch is already the parallelism.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
POLL_S = 1.0
#: Where a LocalCluster's scheduler serves HTTP (no dashboard: health and metrics only).
HTTP_ADDRESS = "127.0.0.1:0"

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ClusterInfo:
    """Where a study runs: "local" or the scheduler's address, and its workers now."""

    address: str
    local: bool
    n_workers: int

    @property
    def label(self) -> str:
        """What a study shows of its cluster: no address (module docstring)."""
        kind = "LocalCluster, TLS" if self.local else "the lab's scheduler"
        return f"{kind} ({self.n_workers} workers)"


@contextmanager
def open_cluster(scheduler: str | None, workers: int) -> Iterator[tuple[Any, ClusterInfo]]:
    """A connected dask.distributed Client and what it runs on; closed on exit."""
    from dask.distributed import Client, LocalCluster
    from distributed.security import Security

    if scheduler:
        client = Client(scheduler, timeout=30)
        try:
            client.wait_for_workers(1, timeout=60)
            n = len(client.scheduler_info(n_workers=-1)["workers"])
            yield client, ClusterInfo(scheduler, False, n)
        finally:
            client.close()
        return
    security = Security.temporary()
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        # No dashboard, but the scheduler still serves its health and metrics routes over HTTP,
        # on 8787 unless told otherwise ("Port 8787 is already in use" with a second cluster
        # or a lab's dashboard running): a free loopback port, nothing published.
        scheduler_kwargs={"dashboard_address": HTTP_ADDRESS},
        # CRITICAL: a worker's task errors reach the study through its futures; what its log
        # adds is the heartbeat a closing cluster's workers fail to send (an ERROR traceback)
        silence_logs=logging.CRITICAL,
        env=WORKER_ENV,
        protocol="tls://",
        security=security,
    )
    client = Client(cluster, security=security)
    try:
        yield client, ClusterInfo(cluster.scheduler_address, True, workers)
    finally:
        client.close()
        cluster.close()


def batch_group(config: dict[str, Any]) -> str:
    """What decides whether two points can share a batch, from their RunConfig (JSON): rate,
    duration, controller (but the per-bellow model), limits and the simulated rig's options."""
    controller = {k: v for k, v in config["controller"].items() if k not in ("model", "profile_id")}
    options = config["simulation"]["options"]
    parts = [config["rate_hz"], config["duration_s"], controller, config["limits"], options]
    return json.dumps(parts, sort_keys=True)


def chunk_size(n_points: int, n_steps: int, batch_points: int, n_workers: int) -> int:
    """Points per task (module docstring)."""
    per_point = n_steps * N_BELLOWS * len(SAMPLE_FIELDS) * 8.0
    memory = max(1, int(MAX_BATCH_BYTES // per_point))
    balance = max(1, math.ceil(n_points / (2 * max(1, n_workers))))
    return max(1, min(batch_points, memory, balance))


def chunks(tasks: list[PointTask], batch_points: int, n_workers: int) -> list[list[PointTask]]:
    """Tasks of points that can share a batch (module docstring), in index order within each."""
    groups: dict[str, list[PointTask]] = {}
    for task in sorted(tasks, key=lambda t: t.index):
        groups.setdefault(batch_group(task.config), []).append(task)
    out: list[list[PointTask]] = []
    for members in groups.values():
        config = members[0].config
        n_steps = round(config["duration_s"] * config["rate_hz"])
        size = chunk_size(len(members), n_steps, batch_points, n_workers)
        out.extend(members[i : i + size] for i in range(0, len(members), size))
    return out


def run_tasks(
    client: Any,
    tasks: list[list[PointTask]],
    on_done: Callable[[list[PointOutcome]], None],
    should_stop: Callable[[], bool],
    label: str = "antrum-study",
) -> bool:
    """Run every task on the cluster, on_done(outcomes) as each completes; False if stopped
    (the tasks still running are cancelled). A task that fails on the cluster (its workers
    died too often, or an error the task itself did not catch) comes back as failed points."""
    from dask.distributed import wait

    token = uuid.uuid4().hex[:8]
    futures = {
        client.submit(run_points, chunk, key=f"{label}-{token}-{i}", pure=False): chunk
        for i, chunk in enumerate(tasks)
    }
    pending = set(futures)
    while pending:
        if should_stop():
            client.cancel(list(pending))
            return False
        try:
            done, not_done = wait(list(pending), timeout=POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:
            continue
        pending = set(not_done)
        for future in done:
            on_done(_outcomes(future, futures[future]))
    return True


def _outcomes(future: Any, chunk: list[PointTask]) -> list[PointOutcome]:
    try:
        result: list[PointOutcome] = future.result()
        return result
    except Exception as exc:  # the cluster's failure, reported on the points it held
        log.warning("a study task failed on the cluster: %r", exc)
        reason = f"the task failed on the cluster: {type(exc).__name__}: {exc}"[:2000]
        return [PointOutcome(t.index, "failed", reason, worker="") for t in chunk]
