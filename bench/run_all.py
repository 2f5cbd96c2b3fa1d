"""`make bench`: every benchmark script, one after the other, figures on stdout."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCRIPTS = [
    "bench_controller.py",
    "bench_robustness.py",
    "bench_identification.py",
    "bench_twin.py",
    "bench_serial.py",
    "bench_hil.py",
    "bench_hil_tracking.py",
    "bench_service.py",
    "bench_one_clock.py",
    "bench_storage.py",
    "bench_estop_reads.py",
    "bench_studies.py",
    "bench_protocols.py",
    "bench_suspension.py",
]


def main() -> int:
    status = 0
    for name in SCRIPTS:
        path = HERE / name
        if not path.exists():
            continue
        print(f"\n##### {name}", flush=True)
        status |= subprocess.call([sys.executable, str(path)])
    return status


if __name__ == "__main__":
    sys.exit(main())
