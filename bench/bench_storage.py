"""Storage benchmark: two 4 h, 100 Hz runs in the block store and in revision 0001's
row-per-sample layout, side by side, in one process run.

Data: the simulated rig (round gelatin, postprandial, admittance off and on, seed 1, not real
time) for SEGMENT_S seconds each, repeated to the run's length with steps counting on and the
loop's own clock t_s = step · dt. The segment is a whole number of reference periods, so the
references continue seamlessly; blocks (1024 steps) never repeat, since SEGMENT_S · 100 is not a
multiple of 1024, so every block packs as real data would (the same figures for a plain
simulated segment are printed for comparison).

Both layouts are written the writer's way: batches of 64 steps, one transaction each, the new
one through the real SampleWriter thread. Then:
- new layout: `antrum serve` on that database, over HTTP: the run page's whole-run plot request,
  a 60 s window (buckets) and a 10 s zoom (every sample), compare of the two runs, the CSV and
  Parquet exports streamed, and the server's peak resident memory (VmHWM) after each;
- old layout: the same operations with revision 0001's code (kept here: the page's strided
  `every` read, its JSON, compare by three whole-run loads, per-row CSV formatting), each in a
  fresh process whose peak resident memory is reported.
Exports are streamed three times (median) and also given per server CPU-second, a figure that
depends less on what else runs on the machine. Prints figures;
asserts nothing. Usage: python bench/bench_storage.py [--hours H] [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import sqlite3
import subprocess
import sys
import tempfile
import time
from itertools import chain
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import Connection, text
from sqlmodel import Session

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "support"))

from harness import Service  # noqa: E402

from backend.db import crud  # noqa: E402
from backend.db.engine import make_engine  # noqa: E402
from backend.db.migrate import alembic_config, upgrade_head  # noqa: E402
from backend.db.models import Run  # noqa: E402
from backend.runconfig.model import AdmittanceConfig, RunConfig  # noqa: E402
from backend.runs.run_end import store_end  # noqa: E402
from backend.storage import legacy_rows, run_samples  # noqa: E402
from backend.storage.layout import SIGNALS  # noqa: E402
from backend.storage.writer import SampleWriter  # noqa: E402
from backend.worker.messages import BATCH_COLUMNS, pack_row  # noqa: E402
from controller.motion.trajectory import custom, preset  # noqa: E402
from hardware.simulated.rig import SimulatedRig  # noqa: E402
from loop.closed_loop import SAMPLE_FIELDS, ClosedLoop, LoopSettings, Recording  # noqa: E402
from loop.experiment import score  # noqa: E402

RATE_HZ = 100.0
SEGMENT_S = 200.0  # 10 periods of the postprandial wave (3 per minute)
BATCH = 64
PERIOD_S = 20.0
STREAM_REPEATS = 3  # each export streamed this many times; the median is printed


def run_config(admittance: bool) -> dict[str, Any]:
    """The stored RunConfig of a benchmark run (the paper's wave at this period)."""
    return RunConfig(
        trajectory=custom(frequency_hz=1 / PERIOD_S),
        admittance=AdmittanceConfig(enabled=admittance),
    ).to_dict()


def simulate(admittance: bool) -> np.ndarray:
    settings = LoopSettings(
        rate_hz=RATE_HZ,
        duration_s=SEGMENT_S,
        trajectory=preset("postprandial"),
        admittance_enabled=admittance,
    )
    rig = SimulatedRig("gelatin-round", seed=1)
    loop = ClosedLoop(rig, settings)
    rows = np.empty((settings.n_steps, BATCH_COLUMNS))
    for k in range(settings.n_steps):
        pack_row(rows[k], loop.step())
    rig.close()
    return rows


def batches(segment: np.ndarray, n_steps: int) -> Any:
    """(start, batch) of the run: the segment repeated, the clock counting on."""
    dt = 1.0 / RATE_HZ
    for start in range(0, n_steps, BATCH):
        steps = np.arange(start, min(n_steps, start + BATCH))
        batch = segment[steps % segment.shape[0]]
        batch[:, 0] = steps * dt
        yield start, batch


def new_run(engine: Any, admittance: bool) -> int:
    with Session(engine) as session:
        cfg = run_config(admittance)
        run = Run(object="gelatin-round", mode="postprandial", status="completed", config=cfg)
        run_id = crud.create_run(session, run=run).id
    assert run_id is not None
    return run_id


def file_bytes(path: Path) -> int:
    with sqlite3.connect(path) as db:
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    return sum(p.stat().st_size for p in path.parent.glob(path.name + "*"))


def write_new(path: Path, segments: dict[bool, np.ndarray], n_steps: int) -> tuple[float, int]:
    """Both runs through the real writer thread and the end-of-run seal; (seconds, bytes)."""
    url = f"sqlite:///{path}"
    upgrade_head(url)
    engine = make_engine(url)
    ids = {adm: new_run(engine, adm) for adm in segments}
    writer = SampleWriter(engine, None, end_run=store_end)
    start = time.perf_counter()
    for adm, segment in segments.items():
        for first, batch in batches(segment, n_steps):
            writer.put_samples(ids[adm], first, batch)
    assert writer.flush(timeout_s=3600)
    for run_id in ids.values():  # what the run's final metrics do when it ends
        with engine.begin() as conn:
            assert run_samples.seal_samples(conn, run_id=run_id)
    seconds = time.perf_counter() - start
    writer.close()
    with Session(engine) as session:
        for run_id in ids.values():
            crud.update_run(session, run_id=run_id, n_samples=n_steps)
    engine.dispose()
    return seconds, file_bytes(path)


def write_old(path: Path, segments: dict[bool, np.ndarray], n_steps: int) -> tuple[float, int]:
    """Both runs in revision 0001's table, one transaction per batch; (seconds, bytes)."""
    url = f"sqlite:///{path}"
    from alembic import command

    command.upgrade(alembic_config(url), "0001")
    engine = make_engine(url)
    ids = {}
    with engine.begin() as conn:
        for i, adm in enumerate(segments, start=1):
            conn.execute(
                text(
                    "INSERT INTO run (id, name, operator, notes, object, mode, status, reason, "
                    "config, created_at, n_samples, software_version) VALUES (:i, '', '', '', "
                    "'gelatin-round', 'postprandial', 'completed', '', :c, '2026-01-01', :n, '')"
                ),
                {"i": i, "c": json.dumps(run_config(adm)), "n": n_steps},
            )
            ids[adm] = i
    start = time.perf_counter()
    for adm, segment in segments.items():
        for first, batch in batches(segment, n_steps):
            with engine.begin() as conn:
                legacy_rows.insert_rows(conn, run_id=ids[adm], start_step=first, batch=batch)
    seconds = time.perf_counter() - start
    engine.dispose()
    return seconds, file_bytes(path)


# -- revision 0001's reads, as its crud.py, routes/samples.py and web/js/runs.js did them ------
_OLD_MAX_PLOT_POINTS = 3000  # web/js/runs.js: every = ceil(n / MAX_PLOT_POINTS)
_OLD_ROW = "%d,%.6f," + ",".join(["%.9g"] * (len(SAMPLE_FIELDS) * 5)) + "\n"


def _old_read(
    conn: Connection, run_id: int, t0: float | None = None, t1: float | None = None, every: int = 1
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    s = legacy_rows.SAMPLE
    from sqlalchemy import select

    query = select(s.c.step, s.c.t_s, *(s.c[name] for name in SAMPLE_FIELDS)).where(
        s.c.run_id == run_id
    )
    if t0 is not None:
        query = query.where(s.c.t_s >= t0)
    if t1 is not None:
        query = query.where(s.c.t_s <= t1)
    if every > 1:
        query = query.where(s.c.step % every == 0)
    rows = conn.execute(query.order_by(s.c.step, s.c.bellow)).all()
    width = 2 + len(SAMPLE_FIELDS)
    flat = np.fromiter(chain.from_iterable(rows), np.float64, count=len(rows) * width)
    arr = flat.reshape(-1, 5, width)
    fields = {name: arr[:, :, 2 + i].copy() for i, name in enumerate(SAMPLE_FIELDS)}
    return arr[:, 0, 0].astype(np.int64), arr[:, 0, 1].copy(), fields


def _old_json(steps: np.ndarray, t_s: np.ndarray, fields: dict[str, np.ndarray]) -> int:
    from backend.api.schemas import BaseModel

    class OldSamples(BaseModel):  # revision 0001's SamplesPublic
        run_id: int
        n: int
        every: int
        step: list[int]
        t_s: list[float]
        ref_m: list[list[float]]
        admit_ref_m: list[list[float]]
        disp_m: list[list[float]]
        vel_m_s: list[list[float]]
        force_n: list[list[float]]
        pressure_cmd_pa: list[list[float]]
        pressure_pa: list[list[float]]

    body = OldSamples(
        run_id=1,
        n=len(steps),
        every=1,
        step=steps.tolist(),
        t_s=t_s.tolist(),
        **{name: fields[name].tolist() for name in SAMPLE_FIELDS},
    )
    return len(body.model_dump_json())


def old_operation(name: str, db: str, n_steps: int) -> dict[str, float]:
    engine = make_engine(f"sqlite:///{db}")
    base_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    out: dict[str, float] = {}
    with engine.connect() as conn:
        if name == "plot":
            every = max(1, math.ceil(n_steps / _OLD_MAX_PLOT_POINTS))
            out["bytes"] = _old_json(*_old_read(conn, 1, every=every))
        elif name == "window":
            mid = n_steps / RATE_HZ / 2
            out["bytes"] = _old_json(*_old_read(conn, 1, t0=mid, t1=mid + 9.995))
        elif name == "compare":
            recordings = {}
            for run_id in (1, 2, 1):  # baseline, then a and b (as revision 0001's compare)
                _steps, t_s, fields = _old_read(conn, run_id)
                recordings[run_id] = score(Recording(t_s, fields), PERIOD_S, None)
        elif name == "csv":
            size = 0
            for _steps, batch in legacy_rows.iter_batches(conn, run_id=1, chunk_steps=2000):
                rows = np.concatenate([_steps[:, None], batch], axis=1)
                size += len("".join(_OLD_ROW % tuple(row) for row in rows.tolist()))
            out["bytes"] = size
    out["seconds"] = time.perf_counter() - start
    out["peak_mb"] = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base_kb) / 1024
    return out


def run_old(name: str, db: Path, n_steps: int) -> dict[str, float]:
    cmd = [sys.executable, __file__, "--old-op", name, "--db", str(db), "--steps", str(n_steps)]
    done = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=3600)
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


# -- the new layout through the real server ------------------------------------------------------
def vm_hwm_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def timed(fn: Any, repeat: int = 3) -> tuple[float, Any]:
    best, result = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (/proc/PID/stat), in seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def stream_rate(service: Service, path: str, n_steps: int, pid: int) -> tuple[float, int, float]:
    """(rows/s, bytes, rows per server CPU-second) of one streamed export, the median of
    STREAM_REPEATS: the wall rate depends on what else runs on this shared machine, the
    server's CPU per row much less."""
    rates, cpu_rates, size = [], [], 0
    for _ in range(STREAM_REPEATS):
        start, cpu0, size = time.perf_counter(), cpu_seconds(pid), 0
        with service.client.stream("GET", path) as response:
            for chunk in response.iter_raw(1 << 20):
                size += len(chunk)
        rates.append(n_steps / (time.perf_counter() - start))
        cpu_rates.append(n_steps / max(cpu_seconds(pid) - cpu0, 1e-9))
    return float(np.median(rates)), size, float(np.median(cpu_rates))


def new_reads(db: Path, n_steps: int) -> dict[str, Any]:
    service = Service(db).start()
    assert service.proc is not None
    pid = service.proc.pid
    figures: dict[str, Any] = {"idle_mb": vm_hwm_mb(pid)}
    fields = "&fields=disp_m&fields=force_n&fields=pressure_pa"
    mid = n_steps / RATE_HZ / 2
    requests = {
        "plot": f"/api/runs/1/samples?points=1000{fields}",
        "window60": f"/api/runs/1/samples?points=1000&t0={mid}&t1={mid + 60}{fields}",
        "window": f"/api/runs/1/samples?points=1000&t0={mid}&t1={mid + 9.995}{fields}",
        "compare": "/api/compare?a=1&b=2",
    }
    try:
        # the worker's start (imports: seconds of CPU) would otherwise share the first figures
        service.wait_worker_ready()
        first = time.perf_counter()
        service.client.get(requests["plot"]).raise_for_status()
        figures["plot_first_s"] = time.perf_counter() - first
        for key, path in requests.items():
            seconds, response = timed(lambda path=path: service.client.get(path))
            response.raise_for_status()
            body = response.json()
            figures[key] = (seconds, len(response.content), body.get("kind"), vm_hwm_mb(pid))
        for key, suffix in (("csv", "csv"), ("parquet", "parquet")):
            rate, size, cpu_rate = stream_rate(
                service, f"/api/runs/1/samples.{suffix}", n_steps, pid
            )
            figures[key] = (rate, size, vm_hwm_mb(pid), cpu_rate)
    finally:
        service.stop()
    return figures


def segment_bytes_per_step(segment: np.ndarray) -> float:
    """Packed bytes per step of the plain simulated segment (no repetition)."""
    from backend.storage.blocks import packed_row

    n = (segment.shape[0] // 1024) * 1024
    total = 0
    for start in range(0, n, 1024):
        row, _ = packed_row(start, segment[start : start + 1024])
        total += sum(len(row[name]) for name in SIGNALS) + len(row["summary"])
    return total / n


def report(hours: float, old: dict[str, Any], new: dict[str, Any], n_steps: int) -> None:
    mb = 1e6
    samples = 2 * n_steps * 5
    print(f"\n{'':34}{'blocks (new)':>22}{'rows (revision 0001)':>26}")

    def row(label: str, a: str, b: str) -> None:
        print(f"{label:34}{a:>22}{b:>26}")

    row(
        "database per run-hour",
        f"{new['bytes'] / 2 / hours / mb:.1f} MB",
        f"{old['bytes'] / 2 / hours / mb:.1f} MB",
    )
    row(
        f"database, one {hours:g} h run",
        f"{new['bytes'] / 2 / mb:.1f} MB",
        f"{old['bytes'] / 2 / mb:.1f} MB",
    )
    row(
        "ingest (bellow-samples/s)",
        f"{samples / new['ingest_s']:,.0f}",
        f"{samples / old['ingest_s']:,.0f}",
    )
    r = new["reads"]
    plot = r["plot"]
    row(
        "whole-run plot (the page's GET)",
        f"{plot[0] * 1e3:.0f} ms, {plot[1] / mb:.2f} MB",
        f"{old['plot']['seconds'] * 1e3:.0f} ms, {old['plot']['bytes'] / mb:.2f} MB",
    )
    row("  first request after start", f"{r['plot_first_s'] * 1e3:.0f} ms", "")
    w60 = r["window60"]
    row("60 s window", f"{w60[0] * 1e3:.0f} ms ({w60[2]})", "")
    w = r["window"]
    row(
        "10 s window, every sample",
        f"{w[0] * 1e3:.0f} ms ({w[2]})",
        f"{old['window']['seconds'] * 1e3:.0f} ms",
    )
    c = r["compare"]
    row(
        "compare of the two runs",
        f"{c[0] * 1e3:.0f} ms",
        f"{old['compare']['seconds'] * 1e3:.0f} ms",
    )
    row("CSV export (rows/s)", f"{r['csv'][0]:,.0f}", f"{n_steps / old['csv']['seconds']:,.0f}")
    row("  rows per server CPU-second", f"{r['csv'][3]:,.0f}", "")
    row("  CSV size", f"{r['csv'][1] / mb:.0f} MB", f"{old['csv']['bytes'] / mb:.0f} MB")
    row("Parquet export (rows/s)", f"{r['parquet'][0]:,.0f}", "(none)")
    row("  rows per server CPU-second", f"{r['parquet'][3]:,.0f}", "")
    row("  Parquet size", f"{r['parquet'][1] / mb:.0f} MB", "")
    row("server peak memory (VmHWM)", f"{r['parquet'][2]:.0f} MB", "")
    row("  idle after start", f"{r['idle_mb']:.0f} MB", "")
    for key, label in (("plot", "plot"), ("window60", "60 s window"), ("compare", "compare")):
        row(f"  after {label}", f"{r[key][3]:.0f} MB", "")
    row("  after CSV, after Parquet", f"{r['csv'][2]:.0f}, {r['parquet'][2]:.0f} MB", "")
    for key in ("plot", "window", "compare", "csv"):
        row(f"peak memory added by {key}", "", f"{old[key]['peak_mb']:.0f} MB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--hours", type=float, default=4.0)
    parser.add_argument("--quick", action="store_true", help="0.1 h runs (a smoke check)")
    parser.add_argument("--old-op", help=argparse.SUPPRESS)
    parser.add_argument("--db", help=argparse.SUPPRESS)
    parser.add_argument("--steps", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.old_op:
        print(json.dumps(old_operation(args.old_op, args.db, args.steps)))
        return
    hours = 0.1 if args.quick else args.hours
    n_steps = int(hours * 3600 * RATE_HZ)
    print(f"cpus: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}")
    start = time.perf_counter()
    segments = {False: simulate(False), True: simulate(True)}
    print(
        f"simulated {2 * SEGMENT_S:g} s of the rig in {time.perf_counter() - start:.1f} s; "
        f"two {hours:g} h runs at {RATE_HZ:g} Hz = {2 * n_steps * 5:,} bellow-samples; a plain "
        f"segment packs to {segment_bytes_per_step(segments[True]):.1f} bytes/step"
    )
    tmp = Path(tempfile.mkdtemp(prefix="antrum-storage-"))
    new: dict[str, Any] = {}
    old: dict[str, Any] = {}
    new["ingest_s"], new["bytes"] = write_new(tmp / "blocks.db", segments, n_steps)
    print(f"new layout written in {new['ingest_s']:.1f} s", flush=True)
    old["ingest_s"], old["bytes"] = write_old(tmp / "rows.db", segments, n_steps)
    print(f"old layout written in {old['ingest_s']:.1f} s", flush=True)
    new["reads"] = new_reads(tmp / "blocks.db", n_steps)
    for name in ("plot", "window", "compare", "csv"):
        old[name] = run_old(name, tmp / "rows.db", n_steps)
        print(f"old {name}: {old[name]['seconds']:.1f} s", flush=True)
    report(hours, old, new, n_steps)
    for path in tmp.iterdir():
        path.unlink()
    tmp.rmdir()


if __name__ == "__main__":
    main()
