"""Studies through the real server: its runner process, its LocalCluster, the stored points, the
exports, a point opened as a run, gains applied to a live run, refusals, and a study resumed by
the next server after the first was killed mid-study."""

from __future__ import annotations

import csv
import io
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING

import pyarrow.parquet as pq
import pytest

from backend.storage.layout import PRECISION

if TYPE_CHECKING:
    from harness import ServiceFactory

STUDY = {
    "name": "api study",
    "space": {"stiffness_n_per_m": {"low": 300, "high": 2000, "steps": 4, "log": True}},
    "objects": ["gelatin-round", "gelatin-irregular"],
    "base": {"duration_s": 20},
}


def runners_of(db_path: Path) -> list[int]:
    """Pids of study runner processes working on this database."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        mine = any(str(db_path).encode() in c for c in cmdline)
        if b"backend.studies.runner" in cmdline and mine:
            found.append(int(entry))
    return found


def test_a_study_through_the_api(service_factory: ServiceFactory) -> None:
    service = service_factory()
    client = service.client
    bad = client.post("/api/studies", json={"space": {"stiffness": {"values": [1]}}})
    assert bad.status_code == 422 and "unknown parameter" in bad.text
    missing = client.post("/api/studies", json=STUDY | {"objects": ["calibration:42"]})
    assert missing.status_code == 422 and "no calibration with id '42'" in missing.text
    assert client.get("/api/studies/999").status_code == 404

    live = service.start_run(object="gelatin-round", duration_s=120, realtime=True, rate_hz=100)
    created = client.post("/api/studies", json=STUDY)
    assert created.status_code == 201, created.text
    study_id = created.json()["id"]
    assert client.post("/api/studies", json=STUDY).status_code == 409  # one at a time
    study = service.wait_study(study_id)
    assert study["status"] == "completed", study["reason"]
    assert study["n_done"] == study["n_points"] == 2 * (1 + 4)
    assert client.get(f"/api/runs/{live['id']}").json()["status"] == "running"  # undisturbed

    summary = study["summary"]
    assert summary["progress"]["counts"] == {"done": 10}
    across = summary["groups"]["all objects"]
    assert across["front"] and across["recommended"] in across["front"]
    recommended = summary["recommended"]
    assert recommended["candidate"] == across["recommended"]
    assert recommended["gains"]["stiffness_n_per_m"] == recommended["params"]["stiffness_n_per_m"]

    points = client.get(f"/api/studies/{study_id}/points").json()
    assert [p["point_index"] for p in points] == list(range(10))
    text = client.get(f"/api/studies/{study_id}/points.csv").text
    rows = list(csv.DictReader(io.StringIO(text)))
    table = pq.read_table(io.BytesIO(client.get(f"/api/studies/{study_id}/points.parquet").content))
    assert table.num_rows == len(rows) == 10
    for p, row, mean in zip(points, rows, table.column("mean_force_n").to_pylist(), strict=True):
        assert float(row["mean_force_n"]) == p["mean_force_n"] == mean
        assert row["object"] == p["object"] and row["kind"] == p["kind"]

    candidate = next(p for p in points if p["kind"] == "candidate")
    made = client.post(f"/api/studies/{study_id}/points/{candidate['point_index']}/run")
    assert made.status_code == 200, made.text
    run_id = made.json()["run_id"]
    again = client.post(f"/api/studies/{study_id}/points/{candidate['point_index']}/run")
    assert again.json()["run_id"] == run_id  # simulated once
    run = client.get(f"/api/runs/{run_id}").json()
    assert run["status"] == "completed" and run["n_samples"] == 20 * 18
    where = f"{candidate['object']}, custom, base, seed 1"
    assert run["name"] == f"study {study_id} candidate {candidate['candidate']} · {where}"
    metrics = run["metrics"]
    assert metrics["mean_force_n"] == pytest.approx(candidate["mean_force_n"], rel=1e-9)
    assert metrics["peak_force_n"] == pytest.approx(candidate["peak_force_n"], rel=1e-9)
    tolerance = PRECISION["ref_m"].tolerance
    assert metrics["tracking_rms_m"] == pytest.approx(candidate["tracking_rms_m"], abs=tolerance)
    assert client.post(f"/api/studies/{study_id}/points/999/run").status_code == 404

    applied = client.post(f"/api/studies/{study_id}/apply", json={})
    assert applied.status_code == 200, applied.text
    assert applied.json()["gains"] == recommended["gains"]
    deadline = time.monotonic() + 10
    kinds: set[str] = set()
    while not {"study", "gains"} <= kinds and time.monotonic() < deadline:
        time.sleep(0.2)
        kinds = {e["kind"] for e in client.get(f"/api/runs/{live['id']}/events").json()}
    assert {"study", "gains"} <= kinds
    events = client.get(f"/api/runs/{live['id']}/events").json()
    (study_event,) = [e for e in events if e["kind"] == "study"]
    assert study_event["t_s"] is not None and study_event["t_s"] >= 0  # the run time it came at
    client.post(f"/api/runs/{live['id']}/stop")
    service.wait_run(live["id"])
    idle = client.post(f"/api/studies/{study_id}/apply", json={"candidate": 0})
    assert idle.status_code == 409 and "no run is live" in idle.text

    assert client.delete(f"/api/studies/{study_id}").status_code == 204
    assert client.get(f"/api/studies/{study_id}").status_code == 404
    assert client.get(f"/api/runs/{run_id}").status_code == 200  # the point's run stays


def test_a_study_cut_by_a_server_kill_resumes_its_missing_points(
    service_factory: ServiceFactory,
) -> None:
    first = service_factory()
    spec = STUDY | {
        "space": {"stiffness_n_per_m": {"low": 200, "high": 3000, "steps": 6, "log": True}},
        "objects": ["gelatin-round", "gelatin-irregular", "balloon"],
        "base": {"duration_s": 20},
        "search": {"batch_points": 3},
    }
    study_id = first.client.post("/api/studies", json=spec).json()["id"]
    total = 3 * 7
    deadline = time.monotonic() + 120
    while first.count("study_point", "WHERE status = 'done'") < 6:
        assert time.monotonic() < deadline, "the study did not start"
        time.sleep(0.1)
    first.kill()
    deadline = time.monotonic() + 20
    while runners_of(first.db_path):  # the runner sees its server gone and stops
        assert time.monotonic() < deadline, "the runner outlived its server"
        time.sleep(0.1)
    with first.db() as conn:
        before = dict(
            conn.execute(
                "SELECT point_index, metrics || finished_at FROM study_point WHERE status != "
                "'pending'"
            ).fetchall()
        )
        status = conn.execute("SELECT status FROM study").fetchone()[0]
    assert 6 <= len(before) < total and status == "running"

    second = service_factory()  # the same database
    study = second.wait_study(study_id)
    assert study["status"] == "completed", study["reason"]
    assert study["n_done"] == study["n_points"] == total
    with second.db() as conn:
        after = dict(conn.execute("SELECT point_index, metrics || finished_at FROM study_point"))
    assert sorted(after) == list(range(total))
    assert all(after[i] == before[i] for i in before)  # what was done was not done again
