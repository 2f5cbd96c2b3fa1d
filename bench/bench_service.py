"""Service benchmark: loop timing under streaming load, SQLite ingest, CSV export, stream latency.

1. `antrum serve` in a subprocess (real worker; the viser view open when it is available) with
   three WebSocket clients reading the stream; a real-time simulated run at 100 Hz and at 500 Hz:
   achieved rate, p99 jitter, missed deadlines (targets at 100 Hz: < 0.5 % missed, p99 < 2 ms),
   and the latency from a batch leaving the worker to a client receiving it (target p95 < 100 ms).
2. The sample writer alone: a one-hour run at 100 Hz (360 000 steps, 1.8 M bellow-samples) in
   batches of 64 steps (target >= 100 000 bellow-samples/s), then its CSV export.
Prints figures; asserts nothing. Usage: python bench/bench_service.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from sqlmodel import Session
from websockets.sync.client import connect

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "support"))

from harness import Service, free_port  # noqa: E402

from backend.db import crud  # noqa: E402
from backend.db.engine import make_engine, make_writer_engine  # noqa: E402
from backend.db.migrate import upgrade_head  # noqa: E402
from backend.db.models import Run  # noqa: E402
from backend.runs.run_end import store_end  # noqa: E402
from backend.storage.exports import csv_chunks  # noqa: E402
from backend.storage.writer import SampleWriter  # noqa: E402
from backend.worker.messages import BATCH_COLUMNS  # noqa: E402


class StreamClient(threading.Thread):
    """Reads the stream; records (receive time - sent_wall_s) of every sample message."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url = url
        self.latency_s: list[float] = []
        self.messages = 0
        self.stop = threading.Event()
        self.ready = threading.Event()

    def run(self) -> None:
        with connect(self.url, close_timeout=1) as ws:
            self.ready.set()
            while not self.stop.is_set():
                try:
                    text = ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                now = time.time()
                message = json.loads(text)
                self.messages += 1
                if message.get("type") == "samples":
                    self.latency_s.append(now - message["sent_wall_s"])


def viser_available() -> bool:
    try:
        import backend.view.ring_view  # noqa: F401
    except Exception:
        return False
    return True


def loop_timing(rates: list[tuple[float, float]]) -> None:
    tmp = Path(tempfile.mkdtemp(prefix="antrum-bench-"))
    view = viser_available()
    env = {"ANTRUM_VISER_PORT": str(free_port()) if view else "0"}
    service = Service(tmp / "bench.db", env).start()
    try:
        viser_url = service.client.get("/api/status").json()["viser_url"]
        print(f"3D view: {viser_url or 'not running'}")
        viser_client = _open_viser(viser_url)
        url = service.url.replace("http", "ws") + "/api/stream"
        for rate_hz, duration_s in rates:
            clients = [StreamClient(url) for _ in range(3)]
            for c in clients:
                c.start()
                c.ready.wait(10)
            run = service.start_run(
                object="gelatin-round",
                mode="custom",
                rate_hz=rate_hz,
                duration_s=duration_s,
                realtime=True,
            )
            ended = service.wait_run(run["id"], timeout_s=duration_s * 3 + 30)
            time.sleep(0.3)
            for c in clients:
                c.stop.set()
                c.join(5)
            last = service.client.get("/api/status").json()["loop"]["last_run"]
            _report(rate_hz, duration_s, ended, last, clients)
        if viser_client is not None:
            viser_client.close()
    finally:
        service.stop()


def _open_viser(viser_url: str | None) -> Any:
    """A browser-like viser client (its WebSocket), so the view renders to someone."""
    if not viser_url:
        return None
    try:
        return connect(viser_url.replace("http", "ws"), close_timeout=1, max_queue=None)
    except Exception as exc:  # the figures are still worth having without it
        print(f"  (could not open a viser client: {exc})")
        return None


def _report(
    rate_hz: float,
    duration_s: float,
    ended: dict[str, Any],
    last: dict[str, Any],
    clients: list[StreamClient],
) -> None:
    steps = last["paced_steps"]
    missed = last["missed_deadlines"]
    latency = np.concatenate([c.latency_s for c in clients]) * 1e3
    print(
        f"\nreal-time loop at {rate_hz:g} Hz for {duration_s:g} s ({ended['status']}, "
        f"{ended['n_samples']} steps), 3 stream clients"
    )
    print(f"  achieved rate       {last['achieved_rate_hz']:10.2f} Hz")
    print(
        f"  jitter p99          {last['jitter_p99_ms']:10.3f} ms   "
        f"(max {last['jitter_max_ms']:.3f} ms, scheduler {last['scheduler']})"
    )
    print(
        f"  missed deadlines    {missed:10d}      ({100 * missed / max(steps, 1):.3f} % of {steps})"
    )
    if latency.size:
        print(f"  stream latency p50  {np.percentile(latency, 50):10.2f} ms")
        print(
            f"  stream latency p95  {np.percentile(latency, 95):10.2f} ms   "
            f"(max {latency.max():.2f} ms, {latency.size} messages per 3 clients)"
        )


def ingest_and_export(hours: float) -> None:
    tmp = Path(tempfile.mkdtemp(prefix="antrum-ingest-"))
    url = f"sqlite:///{tmp / 'ingest.db'}"
    upgrade_head(url)
    engine = make_engine(url)
    with Session(engine) as session:
        run = crud.create_run(session, run=Run(object="none", mode="custom", status="completed"))
    assert run.id is not None
    steps = int(hours * 3600 * 100)
    batch_steps = 64
    rng = np.random.default_rng(0)
    batch = rng.standard_normal((batch_steps, BATCH_COLUMNS))
    writer = SampleWriter(make_writer_engine(url), None, end_run=store_end)
    start = time.perf_counter()
    for first in range(0, steps, batch_steps):
        k = min(batch_steps, steps - first)
        b = batch[:k].copy()
        b[:, 0] = (first + np.arange(k)) * 0.01
        writer.put_samples(run.id, first, b)
    writer.flush(timeout_s=600)
    ingest_s = time.perf_counter() - start
    writer.close()
    rows = writer.rows_written
    print(
        f"\nsample ingest: {rows} bellow-samples ({steps} steps at 100 Hz = {hours:g} h) in "
        f"{ingest_s:.2f} s = {rows / ingest_s:,.0f} bellow-samples/s (batches of {batch_steps})"
    )
    start = time.perf_counter()
    size = sum(len(piece) for piece in csv_chunks(engine, run.id))
    export_s = time.perf_counter() - start
    print(
        f"CSV export of that run: {size / 1e6:.1f} MB, {steps} rows in {export_s:.2f} s "
        f"({steps / export_s:,.0f} rows/s)"
    )
    engine.dispose()
    for name in os.listdir(tmp):
        os.remove(tmp / name)


_PROBE = """
import os, time
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10)); policy = 'fifo'
except OSError:
    policy = 'other'
late = []
for _ in range(300):
    t = time.perf_counter(); time.sleep(0.0095); late.append(time.perf_counter() - t - 0.0095)
late.sort()
print(policy, late[int(0.99 * len(late))] * 1e3, late[-1] * 1e3)
"""


def platform_probe() -> None:
    """How late this machine wakes a sleeping process (no Python loop, no service): the floor
    under any loop jitter figure. On an idle PC it is ~0.1 ms; on shared virtual CPUs it is
    what the host scheduler gives."""
    out = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=60)
    policy, p99, worst = out.stdout.split()
    print(
        f"platform: a bare {policy} process sleeping 9.5 ms wakes late by p99 "
        f"{float(p99):.3f} ms, max {float(worst):.3f} ms (3 s sample)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="shorter runs (a smoke check)")
    args = parser.parse_args()
    print(f"cpus: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}")
    platform_probe()
    if args.quick:
        loop_timing([(100.0, 5.0), (500.0, 3.0)])
        ingest_and_export(0.05)
    else:
        loop_timing([(100.0, 30.0), (500.0, 15.0)])
        ingest_and_export(1.0)


if __name__ == "__main__":
    main()
