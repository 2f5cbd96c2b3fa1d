"""Protocol benchmark: how fast protocols simulate, and how fast a long protocol run's page opens.

1. Not real time, through the resolver and the loop as `antrum simulate --protocol` runs them:
   a 2 h MMC (cycle_min 120: phases of 66, 42 and 12 min) at 18 Hz, and side by side in the
   same process a 20 min mmc-demo against a 20 min constant fasting wave (the protocol's own
   cost: a clock check per step and three switches).
2. A 4.5 h fed protocol (a high-fat meal's residence) run by the service at 18 Hz, not real
   time, then the run page's requests timed over HTTP (median of 3): the whole-run plot (the
   block store's envelope), the per-step metrics, and a 60 s window.
Prints figures; asserts nothing. Usage: python bench/bench_protocols.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "support"))

from harness import Service  # noqa: E402

from backend.runconfig.build import loop_settings, simulated_rig  # noqa: E402
from backend.runconfig.protocol import ProtocolSteps  # noqa: E402
from backend.runconfig.request import RunCreate  # noqa: E402
from backend.runconfig.resolve import NoLookups, ServiceDefaults, resolve  # noqa: E402
from controller.motion.protocol_presets import fed, mmc, mmc_demo  # noqa: E402
from loop.closed_loop import run_closed_loop  # noqa: E402

RATE_HZ = 18.0


def simulate(body: dict[str, Any]) -> tuple[float, int]:
    """(wall s, steps) of one run of the request, not real time."""
    request = RunCreate.model_validate({"realtime": False, "rate_hz": RATE_HZ, **body})
    config = resolve(request, ServiceDefaults(rate_hz=RATE_HZ), NoLookups())
    rig = simulated_rig(config)
    start = time.perf_counter()
    recording = run_closed_loop(rig, loop_settings(config))
    return time.perf_counter() - start, len(recording)


def inline(protocol: Any) -> dict[str, Any]:
    return {"protocol": ProtocolSteps.of(protocol).model_dump(mode="json")}


def timed(service: Service, path: str) -> tuple[float, int]:
    runs = []
    for _ in range(3):
        start = time.perf_counter()
        response = service.client.get(path)
        runs.append(time.perf_counter() - start)
        response.raise_for_status()
    return statistics.median(runs), len(response.content)


def long_run(hours: float) -> None:
    with tempfile.TemporaryDirectory() as folder:
        service = Service(Path(folder) / "antrum.db").start()
        try:
            service.wait_worker_ready()
            body = {**inline(fed(hours * 60)), "rate_hz": RATE_HZ, "realtime": False}
            start = time.perf_counter()
            run = service.start_run(**body)
            ended = service.wait_run(run["id"], timeout_s=3600)
            wall = time.perf_counter() - start
            steps = service.stored_samples(run["id"]) // 5
            print(
                f"{hours:g} h fed protocol at {RATE_HZ:g} Hz by the service: {steps} steps, "
                f"{ended['status']}, {wall:.1f} s from the request to its stored end"
            )
            rid = run["id"]
            fields = "&fields=disp_m&fields=force_n&fields=pressure_pa"
            mid = steps / RATE_HZ / 2
            for label, path in (
                ("whole-run plot (1000 points)", f"/api/runs/{rid}/samples?points=1000{fields}"),
                ("metrics by step", f"/api/runs/{rid}/metrics?by=step"),
                ("60 s window", f"/api/runs/{rid}/samples?points=1000&t0={mid}&t1={mid + 60}"
                 f"{fields}"),
            ):  # fmt: skip
                seconds, size = timed(service, path)
                print(f"  {label:<30} {seconds * 1e3:8.1f} ms median of 3, {size / 1e3:.0f} kB")
        finally:
            service.stop()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="a 30 min MMC-less run of each")
    args = parser.parse_args()
    print("simulation, not real time, 18 Hz, round gelatin, seed 1")
    demo_s, demo_n = simulate(inline(mmc_demo()))
    wave_s, wave_n = simulate({"mode": "fasting", "duration_s": 1200.0})
    print(f"  mmc-demo (20 min)         {demo_s:6.1f} s  {demo_n / demo_s:7.0f} steps/s")
    print(f"  fasting wave (20 min)     {wave_s:6.1f} s  {wave_n / wave_s:7.0f} steps/s")
    print(f"  ratio protocol / wave     {demo_s / wave_s:6.3f}  (one process, one after the other)")
    if not args.quick:
        two_s, two_n = simulate(inline(mmc(120.0)))
        print(f"  mmc, 2 h cycle            {two_s:6.1f} s  {two_n / two_s:7.0f} steps/s "
              f"({two_n / RATE_HZ / two_s:.0f}x real time)")  # fmt: skip
    long_run(0.5 if args.quick else 4.5)


if __name__ == "__main__":
    main()
