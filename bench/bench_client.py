"""antrum.client benchmark: a whole 1 h, 100 Hz run into a DataFrame, beside the CSV export and
the JSON pages, side by side in one process run.

Data: as bench_storage.py makes it (the simulated rig, round gelatin, postprandial, admittance
off, seed 1, a 200 s segment repeated to the run's length with the clock counting on), written
through the real SampleWriter into a fresh database; then `antrum serve` on it and, each REPEATS
times (median printed):
- run.samples(): the Parquet export on the wire, read into a pandas DataFrame (the client's way);
- run.export("run.csv") streamed to disk, then pandas.read_csv of it (dtype float);
- run.samples(wire="json"): every sample through the bounded JSON answers (10,000 steps a page),
  once (it is slow).
Prints figures; asserts nothing. Usage: python bench/bench_client.py [--hours H] [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "support"))
sys.path.insert(0, str(REPO / "bench"))

from bench_storage import RATE_HZ, simulate, write_new  # noqa: E402
from harness import Service  # noqa: E402

from antrum.client import Client  # noqa: E402


def timed(fn: object, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()  # type: ignore[operator]
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    n_steps = round(args.hours * 3600 * RATE_HZ)
    with tempfile.TemporaryDirectory() as folder:
        db = Path(folder) / "antrum.db"
        print(f"writing a {args.hours:g} h run at {RATE_HZ:g} Hz ({n_steps} steps) ...", flush=True)
        write_new(db, {False: simulate(False)}, n_steps)
        service = Service(db).start()
        try:
            with Client(service.url) as lab:
                run = lab.run(1)
                seconds, frame = timed(run.samples, args.repeats)
                assert isinstance(frame, pd.DataFrame)
                rows, cols = frame.shape
                csv_path = Path(folder) / "run.csv"
                export_s, _ = timed(lambda: run.export(csv_path), args.repeats)
                read_s, _ = timed(lambda: pd.read_csv(csv_path, dtype=float), args.repeats)
                json_s, json_frame = timed(lambda: run.samples(wire="json"), 1)
                assert isinstance(json_frame, pd.DataFrame)
                same = json_frame.equals(frame)
        finally:
            service.close()
    csv_total = export_s + read_s
    shape = f"{rows} rows x {cols} columns ({args.hours:g} h at {RATE_HZ:g} Hz)"
    print(f"\n{shape}, median of {args.repeats}")
    print(f"  run.samples() (Parquet on the wire -> DataFrame)   {seconds:7.2f} s")
    print(f"  CSV export streamed to disk                         {export_s:7.2f} s")
    print(f"  ... then pandas.read_csv                            {read_s:7.2f} s")
    print(f"  CSV export + read_csv                               {csv_total:7.2f} s   "
          f"({csv_total / seconds:.1f}x samples())")  # fmt: skip
    print(f"  run.samples(wire='json') (36 bounded JSON pages)    {json_s:7.2f} s   "
          f"({json_s / seconds:.1f}x samples(); same frame: {same})")  # fmt: skip


if __name__ == "__main__":
    main()
