"""The twin through the real service: identification and overlay times, replay exactness.

`antrum serve` in a subprocess on a temporary database (real worker, real twin process). On a
simulated rig with its bellows perturbed by ±30 % (seed 31): an identification run (60 s at
100 Hz, five bellows), identified twice (two profiles), each POST /api/profiles timed from the
request to the stored profile (target < 10 s); a 60 s paper run into the round gelatin at 18 Hz
and one at 100 Hz, each overlaid three times, on each profile and on the run's own rig (three
different (run, profile) pairs, so none comes from the cache), GET /api/runs/{id}/twin timed
from the request to the answer (target < 2 s), median printed, then once from the cache; the
overlay NRMSE on the profile; and a replay of the 18 Hz run, compared step by step (GET
.../difference). Prints figures; asserts nothing.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "support"))

from harness import Service  # noqa: E402

HIDDEN = {"seed": 31, "options": {"perturbation": 0.3}}


def job_done(service: Service, job: dict[str, Any]) -> dict[str, Any]:
    while job["state"] not in ("done", "failed"):
        time.sleep(0.02)
        job = service.client.get(f"/api/jobs/{job['id']}").json()
    return job


def main() -> int:
    with tempfile.TemporaryDirectory() as folder:
        service = Service(Path(folder) / "antrum.db").start()
        try:
            return measure(service)
        finally:
            service.stop()


def measure(service: Service) -> int:
    c = service.client
    c.get("/api/profiles")  # starts the twin process, as the page does
    ident = service.wait_run(
        service.start_run(
            mode="identify", object="none", rate_hz=100.0, duration_s=60.0, realtime=False,
            simulation=HIDDEN,
        )["id"],
        timeout_s=600,
    )  # fmt: skip
    fit_s, profiles = [], []
    for name in ("A", "B"):
        t0 = time.perf_counter()
        job = job_done(
            service, c.post("/api/profiles", json={"run_id": ident["id"], "name": name}).json()
        )
        fit_s.append(time.perf_counter() - t0)
        profiles.append(job["result"]["profile_id"])
    runs = {}
    for rate in (18.0, 100.0):
        body = dict(object="gelatin-round", rate_hz=rate, duration_s=60.0, realtime=False)
        runs[rate] = service.wait_run(service.start_run(**body, simulation=HIDDEN)["id"], 600)
    print("== the twin through the service (60 s runs, bellows ±30 % off the design, seed 31)")
    print(f"identification of a 60 s run at 100 Hz, request to stored profile: "
          f"{', '.join(f'{s:.2f}' for s in fit_s)} s (target < 10 s)")  # fmt: skip
    for rate, run in runs.items():
        times = []
        for profile in [*profiles, None]:
            query = "" if profile is None else f"?profile={profile}"
            t0 = time.perf_counter()
            c.get(f"/api/runs/{run['id']}/twin{query}", timeout=600).raise_for_status()
            times.append(time.perf_counter() - t0)
        cached_t0 = time.perf_counter()
        c.get(f"/api/runs/{run['id']}/twin?profile={profiles[0]}")
        cached = time.perf_counter() - cached_t0
        first = c.get(f"/api/runs/{run['id']}/twin?profile={profiles[0]}").json()
        x, f = first["signals"]["disp_m"]["worst"], first["signals"]["force_n"]["worst"]
        print(
            f"overlay of the {rate:g} Hz run: request to answer median "
            f"{statistics.median(times):.2f} s (each: {', '.join(f'{t:.2f}' for t in times)}; "
            f"simulation alone {first['simulated_s']:.2f} s; cached {1e3 * cached:.0f} ms); "
            f"NRMSE on the profile, worst bellow: x {100 * x:.2f} %, F {100 * f:.2f} % "
            "(targets 5 %, 10 %)"
        )
    replay = c.post(f"/api/runs/{runs[18.0]['id']}/replay", json={}).json()
    service.wait_run(replay["id"], 600)
    diff = c.get(f"/api/runs/{replay['id']}/difference").json()
    print(f"replay of the 18 Hz run: identical {diff['identical']} over {diff['steps_compared']} "
          f"steps, largest |difference| {max(diff['max_abs_difference'].values()):g}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
