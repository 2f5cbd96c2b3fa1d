"""Study benchmark: batched simulation speed, Dask scaling, a 2000-point study, the live loop.

1. One core: a batch of points (60 s at 18 Hz, the two gels) in one batched loop against the
   same points run one by one: simulated seconds per CPU-second of the computing thread
   (target >= 1000x real time at 18 Hz).
2. The same study through the whole path (StudyRunner: planning, Dask LocalCluster, SQLite) on
   1 and on 2 worker processes: wall time, points/s and the scaling (target >= 1.7x).
3. A 2000-point study of 60 s runs at 18 Hz on 2 workers, end to end (target < 5 minutes).
4. The rig's real-time loop (`antrum serve`, a 100 Hz run of 30 s on the simulated rig) alone
   and while the service runs a study: achieved rate, p99 jitter and missed deadlines.
Prints figures side by side; asserts nothing. Usage: python bench/bench_studies.py [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "support"))

from harness import Service  # noqa: E402
from sqlmodel import Session  # noqa: E402

from backend.db.engine import make_engine  # noqa: E402
from backend.db.migrate import upgrade_head  # noqa: E402
from backend.db.study_models import Study  # noqa: E402
from backend.runconfig.resolve import NoLookups, ServiceDefaults  # noqa: E402
from backend.studies import plan, store  # noqa: E402
from backend.studies.execute import PointTask, run_points  # noqa: E402
from backend.studies.runner import StudyRunner  # noqa: E402
from backend.studies.spec import StudySpec  # noqa: E402

RATE_HZ = 18.0
DURATION_S = 60.0


def grid_spec(n_stiffness: int, n_damping: int, n_mass: int, duration_s: float) -> StudySpec:
    """Gains over both gels: 2 scenarios x (1 + n_stiffness n_damping n_mass) points."""
    return StudySpec.model_validate(
        {
            "name": "bench",
            "objects": ["gelatin-irregular", "gelatin-round"],
            "base": {"duration_s": duration_s, "rate_hz": RATE_HZ},
            "space": {
                "stiffness_n_per_m": {"low": 200, "high": 3000, "steps": n_stiffness, "log": True},
                "damping_n_s_per_m": {"low": 60, "high": 300, "steps": n_damping},
                "mass_kg": {"low": 5, "high": 20, "steps": n_mass},
            },
        }
    )


def one_core(n_points: int, duration_s: float) -> None:
    spec = grid_spec(n_points // 2, 1, 1, duration_s)
    scenarios = plan.scenarios(spec)
    tasks = [
        PointTask(
            plan.candidate_index(spec, c, s.index),
            plan.point_config(spec, s, params, ServiceDefaults(), NoLookups()).to_dict(),
        )
        for c, params in enumerate(plan.grid_candidates(spec.space))
        for s in scenarios
    ]
    start = time.thread_time()
    batched = run_points(tasks)
    batched_cpu = time.thread_time() - start
    alone = tasks[:4]
    start = time.thread_time()
    for task in alone:
        run_points([task])
    alone_cpu = (time.thread_time() - start) / len(alone)
    sim = sum(o.sim_s for o in batched)
    print(f"\n1. one core, {len(tasks)} points of {duration_s:g} s at {RATE_HZ:g} Hz (two gels)")
    print(f"   {'':<28}{'CPU s':>10}{'sim-s / CPU-s':>16}{'points / CPU-s':>16}")
    print(
        f"   {'one batch of ' + str(len(tasks)):<28}{batched_cpu:>10.2f}"
        f"{sim / batched_cpu:>16.0f}{len(tasks) / batched_cpu:>16.2f}"
    )
    print(
        f"   {'one point alone (mean of 4)':<28}{alone_cpu:>10.2f}"
        f"{duration_s / alone_cpu:>16.0f}{1 / alone_cpu:>16.2f}"
    )


def run_study(spec: StudySpec, workers: int) -> dict[str, Any]:
    """The whole path on a fresh SQLite file: returns wall time, points and CPU figures."""
    folder = Path(tempfile.mkdtemp(prefix="antrum-bench-study-"))
    url = f"sqlite:///{folder / 'study.db'}"
    upgrade_head(url)
    engine = make_engine(url)
    with Session(engine) as session:
        row = Study(
            name="bench",
            spec=spec.to_dict(),
            defaults=dataclasses.asdict(ServiceDefaults()),
            n_points=spec.n_points,
            owner="cli",
        )
        study_id = store.create_study(session, study=row).id
    assert study_id is not None
    start = time.perf_counter()
    status = StudyRunner(engine, study_id, workers=workers).run()
    wall = time.perf_counter() - start
    with Session(engine) as session:
        points = store.points(session, study_id=study_id)
    engine.dispose()
    cpu = sum(p.cpu_s or 0.0 for p in points)
    sim = sum(p.sim_s or 0.0 for p in points)
    done = sum(p.status == "done" for p in points)
    return {"status": status, "wall_s": wall, "points": len(points), "done": done, "cpu_s": cpu,
            "sim_s": sim}  # fmt: skip


def scaling(spec: StudySpec) -> None:
    one = run_study(spec, 1)
    two = run_study(spec, 2)
    print(f"\n2. a study of {spec.n_points} points ({spec.base.duration_s:g} s at {RATE_HZ:g} Hz) "
          "through StudyRunner, Dask LocalCluster and SQLite")  # fmt: skip
    print(f"   {'workers':<10}{'wall s':>10}{'points/s':>10}{'sim-s/CPU-s':>13}{'status':>12}")
    for n, r in ((1, one), (2, two)):
        print(
            f"   {n:<10}{r['wall_s']:>10.1f}{r['points'] / r['wall_s']:>10.1f}"
            f"{r['sim_s'] / r['cpu_s']:>13.0f}{r['status']:>12}"
        )
    print(f"   scaling 1 -> 2 workers: {one['wall_s'] / two['wall_s']:.2f}x (wall time, "
          "cluster start-up included)")  # fmt: skip


def big_study(spec: StudySpec) -> None:
    r = run_study(spec, 2)
    print(f"\n3. {r['points']} points of {spec.base.duration_s:g} s at {RATE_HZ:g} Hz, 2 workers: "
          f"{r['wall_s']:.1f} s wall ({r['status']}, {r['done']} done), "
          f"{r['points'] / r['wall_s']:.1f} points/s, {r['sim_s'] / r['cpu_s']:.0f} sim-s/CPU-s, "
          f"{r['sim_s'] / r['wall_s']:.0f}x real time on the machine")  # fmt: skip


def _loop_run(service: Service, duration_s: float) -> dict[str, Any]:
    run = service.start_run(object="gelatin-round", rate_hz=100.0, duration_s=duration_s)
    service.wait_run(run["id"], timeout_s=duration_s * 3 + 30)
    time.sleep(0.3)
    return dict(service.client.get("/api/status").json()["loop"]["last_run"])


def _wait_computing(service: Service, study_id: int) -> None:
    """Until the study's cluster is up and its workers are on the candidates (the start-up,
    its imports and the planning are over)."""
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        study = service.client.get(f"/api/studies/{study_id}").json()
        if study["cluster"] and study["n_done"] > 0:
            time.sleep(2.0)
            return
        time.sleep(0.5)


def live_loop(duration_s: float, study: StudySpec) -> None:
    folder = Path(tempfile.mkdtemp(prefix="antrum-bench-live-"))
    service = Service(folder / "live.db", {"ANTRUM_VISER_PORT": "0"}).start()
    try:
        alone = _loop_run(service, duration_s)
        body = study.to_dict()
        created = service.client.post("/api/studies", json=body).json()
        _wait_computing(service, created["id"])
        during = _loop_run(service, duration_s)
        progress = service.client.get(f"/api/studies/{created['id']}").json()
        service.client.post(f"/api/studies/{created['id']}/stop")
    finally:
        service.stop()
    print(f"\n4. the real-time loop, 100 Hz for {duration_s:g} s on the simulated rig, alone, then "
          f"while the service runs a study on {progress['cluster']} (its baselines done, its "
          f"workers on the candidates; {progress['n_done']}/{progress['n_points']} points done "
          "by the end of the run)")  # fmt: skip
    print(f"   {'':<22}{'rate Hz':>10}{'jitter p99 ms':>15}{'max ms':>9}{'missed':>8}{'steps':>8}")
    for label, r in (("alone", alone), ("during a study", during)):
        print(
            f"   {label:<22}{r['achieved_rate_hz']:>10.2f}{r['jitter_p99_ms']:>15.3f}"
            f"{r['jitter_max_ms']:>9.3f}{r['missed_deadlines']:>8d}{r['paced_steps']:>8d}"
        )
    print(f"   scheduler: {during.get('scheduler')}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="smaller studies (a smoke check)")
    args = parser.parse_args()
    print(f"cpus: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}")
    if args.quick:
        one_core(40, 20.0)
        scaling(grid_spec(10, 2, 1, 20.0))
        big_study(grid_spec(10, 2, 2, 20.0))
        live_loop(10.0, grid_spec(10, 2, 2, 20.0))
        return
    one_core(200, DURATION_S)
    # 1002 points: on a smaller study the cluster's start-up (a few seconds) hides the scaling
    scaling(grid_spec(25, 5, 4, DURATION_S))
    big_study(grid_spec(25, 5, 8, DURATION_S))  # 2002 points
    live_loop(30.0, grid_spec(25, 5, 8, DURATION_S))


if __name__ == "__main__":
    main()
