"""One clock and the e-stop path, through the service (prints figures, asserts nothing).

1. The serial rig on the firmware emulator through `antrum serve --rig serial`: a real-time run
   at 18, 50 and 100 Hz, paced by the worker's DeadlinePacer alone (the SerialRig only services
   its line): achieved rate, missed deadlines, jitter p99; then a stop, and how long it took
   from the request to the vent (worker-measured, one monotonic clock).
2. The e-stop on the simulated rig during a 50 Hz run, repeated: answer time at the client and
   the time until the worker acknowledged its vent (server-measured).
Usage: python bench/bench_one_clock.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "support"))

from harness import Service  # noqa: E402

from hardware.firmware.host.emulator import EmulatorProcess, build_emulator  # noqa: E402


def serial_clock(seconds: float) -> None:
    print("\nserial rig on the emulator through the service (one clock: the worker's pacer)")
    binary = build_emulator()
    for rate_hz in (18.0, 50.0, 100.0):
        tmp = Path(tempfile.mkdtemp(prefix="antrum-clock-"))
        with EmulatorProcess(binary).start() as emu:
            env = {"ANTRUM_RIG": "serial", "ANTRUM_SERIAL_PORT": emu.port}
            service = Service(tmp / "clock.db", env).start()
            try:
                run = service.start_run(object="none", duration_s=seconds, rate_hz=rate_hz)
                service.wait_run(run["id"], timeout_s=seconds + 60)
                last = service.client.get("/api/status").json()["loop"]["last_run"]
                live = service.start_run(object="none", duration_s=60.0, rate_hz=rate_hz)
                service.wait_steps(live["id"], 10)
                service.client.post(f"/api/runs/{live['id']}/stop")
                stop = service.client.get("/api/status").json()["loop"]["last_run"]
            finally:
                service.stop()
        steps, missed = last["paced_steps"], last["missed_deadlines"]
        print(
            f"  {rate_hz:5.0f} Hz, {seconds:g} s: achieved {last['achieved_rate_hz']:8.3f} Hz "
            f"({100 * (last['achieved_rate_hz'] / rate_hz - 1):+.2f} %), missed {missed} of "
            f"{steps} ({100 * missed / max(steps, 1):.2f} %), jitter p99 "
            f"{last['jitter_p99_ms']:.2f} ms; stop acted in {stop['stop_latency_ms']:.2f} ms "
            f"(period {1e3 / rate_hz:.1f} ms)"
        )


def estop_latency(repeats: int) -> None:
    tmp = Path(tempfile.mkdtemp(prefix="antrum-estop-"))
    service = Service(tmp / "estop.db").start()
    answered, acked = [], []
    try:
        for _ in range(repeats):
            run = service.start_run(object="gelatin-round", duration_s=30.0, rate_hz=50.0)
            service.wait_steps(run["id"], 5)
            t0 = time.perf_counter()
            body = service.client.post("/api/estop").json()
            answered.append((time.perf_counter() - t0) * 1e3)
            acked.append(body["elapsed_ms"])
            service.wait_run(run["id"], timeout_s=10)
    finally:
        service.stop()
    a, k = np.array(answered), np.array(acked)
    print(f"\ne-stop during a 50 Hz simulated run, {repeats} times (worker alive)")
    print(
        f"  vent acknowledged   p50 {np.percentile(k, 50):6.2f} ms  p99 {np.percentile(k, 99):6.2f}"
        f" ms  max {k.max():6.2f} ms"
    )
    print(
        f"  answer at client    p50 {np.percentile(a, 50):6.2f} ms  p99 {np.percentile(a, 99):6.2f}"
        f" ms  max {a.max():6.2f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="shorter runs (a smoke check)")
    args = parser.parse_args()
    print(f"cpus: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}")
    serial_clock(3.0 if args.quick else 10.0)
    estop_latency(5 if args.quick else 20)


if __name__ == "__main__":
    main()
