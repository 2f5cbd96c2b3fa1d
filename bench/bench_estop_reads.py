"""E-stop answer time while clients read a run's samples or the list of runs, against a baseline.

For each server (this checkout; with --baseline PYTHON also a server started by that
interpreter, e.g. another checkout's virtualenv): `antrum serve` in a subprocess, a 120 s run
at 100 Hz (12 000 steps, `realtime: false`), then --readers threads in a process of their own
reading `GET /api/runs/{id}/samples?points=1200` (--read runs: the run copied to 1000 rows,
`GET /api/runs?limit=1000`, 1.8 MB) for --seconds while this process posts
`POST /api/estop` every 0.2 s (idle: each goes to the worker and back, as a live one does).
Prints the e-stop's answer time (median, p95, max, over every post; the p95 of the time until
the route began and of the worker's confirmation) and the reads answered per second; then the
ratios, this checkout against the baseline. 64 readers are more than the server's 40 request
threads. The fault matrix's safety bound (100 ms) is checked by the test suite; this prints the
figures. Asserts nothing.

Usage: python bench/bench_estop_reads.py [--baseline PYTHON] [--read samples|runs --readers N]
(without --read: the SCENARIOS below, 16 and 64 sample readers and 8 readers of the runs)
"""

from __future__ import annotations

import argparse
import sqlite3
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "support"))

from harness import Readers, Service  # noqa: E402

#: What the readers GET: a 1200-bucket window of the run, or the list of 1000 runs.
READS = {"samples": "/api/runs/{run_id}/samples?points=1200", "runs": "/api/runs?limit=1000"}


def copy_run(db_path: Path, run_id: int, copies: int) -> None:
    """`copies` more rows like the run's in the run table (configuration and metrics included):
    a lab's list of runs without running each one."""
    with sqlite3.connect(db_path, timeout=30) as conn:
        names = [r[1] for r in conn.execute("PRAGMA table_info(run)") if r[1] != "id"]
        cols = ", ".join(names)
        for _ in range(copies):
            conn.execute(f"INSERT INTO run ({cols}) SELECT {cols} FROM run WHERE id = ?", (run_id,))


def measure(python: str, seconds: float, readers: int, read: str) -> dict[str, float]:
    """One server: e-stop answer times (ms) under `readers` clients, split into the time until
    the route began (its `received_unix_s`) and the worker's confirmation (`elapsed_ms`), and
    the reads answered per second."""
    with tempfile.TemporaryDirectory() as tmp:
        service = Service(Path(tmp) / "bench.db", python=python).start()
        try:
            service.wait_worker_ready()
            run = service.start_run(object="gelatin-round", duration_s=120.0, rate_hz=100.0,
                                    realtime=False)  # fmt: skip
            service.wait_run(run["id"], timeout_s=120)
            if read == "runs":
                copy_run(service.db_path, run["id"], 999)
            path = READS[read].format(run_id=run["id"])
            reading = Readers(service.url, path, seconds, readers)
            time.sleep(1.0)  # all readers in flight
            answered, to_route, confirmed = [], [], []
            deadline = time.monotonic() + seconds - 1.5
            while time.monotonic() < deadline:
                sent_unix_s, t0 = time.time(), time.perf_counter()
                response = service.client.post("/api/estop", timeout=10.0)
                answered.append((time.perf_counter() - t0) * 1e3)
                assert response.status_code == 200, response.text
                body = response.json()
                to_route.append((body["received_unix_s"] - sent_unix_s) * 1e3)
                confirmed.append(body["elapsed_ms"])
                time.sleep(0.2)
            codes = reading.codes()
        finally:
            service.stop()
    ms = np.array(answered)
    return {
        "estops": float(ms.size),
        "median_ms": float(np.median(ms)),
        "p95_ms": float(np.percentile(ms, 95)),
        "max_ms": float(ms.max()),
        "to_route_p95_ms": float(np.percentile(to_route, 95)),
        "confirm_p95_ms": float(np.percentile(confirmed, 95)),
        "reads_per_s": len(codes) / seconds,
        "reads_ok": float(all(c == 200 for c in codes)),
    }


#: What `make bench` measures: (what the clients read, how many of them).
SCENARIOS = [("samples", 16), ("samples", 64), ("runs", 8)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", help="a Python whose `backend` is the code to compare with")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--readers", type=int, help="concurrent reading clients (with --read)")
    parser.add_argument("--read", choices=sorted(READS), help="what they GET (default: SCENARIOS)")
    args = parser.parse_args()
    servers = {"this checkout": sys.executable}
    if args.baseline:
        servers["baseline"] = args.baseline
    scenarios = SCENARIOS if args.read is None else [(args.read, args.readers or 16)]
    for read, readers in scenarios:
        figures = {name: measure(py, args.seconds, readers, read) for name, py in servers.items()}
        report(f"{readers} clients reading GET {READS[read]}", figures)


def report(title: str, figures: dict[str, dict[str, float]]) -> None:
    print(f"\n{title}")
    print(f"{'server':<14} {'e-stops':>7} {'median ms':>10} {'p95 ms':>8} {'max ms':>8} "
          f"{'to route p95':>13} {'confirm p95':>12} {'reads/s':>8} {'all 200':>8}")  # fmt: skip
    for name, f in figures.items():
        ok = str(bool(f["reads_ok"]))
        print(f"{name:<14} {f['estops']:>7.0f} {f['median_ms']:>10.1f} {f['p95_ms']:>8.1f} "
              f"{f['max_ms']:>8.1f} {f['to_route_p95_ms']:>13.1f} {f['confirm_p95_ms']:>12.1f} "
              f"{f['reads_per_s']:>8.1f} {ok:>8}")  # fmt: skip
    if "baseline" in figures:
        new, old = figures["this checkout"], figures["baseline"]
        p95, worst = old["p95_ms"] / new["p95_ms"], old["max_ms"] / new["max_ms"]
        reads = new["reads_per_s"] / old["reads_per_s"]
        print(f"e-stop answer, baseline / this checkout: p95 {p95:.1f}x, max {worst:.1f}x; "
              f"reads answered per second, this checkout / baseline: {reads:.2f}x")  # fmt: skip


if __name__ == "__main__":
    main()
