"""A study's size through the service: one it would not run in ANTRUM_STUDY_MAX_S is refused
with its estimate and stores nothing; a dry run answers the estimate and starts nothing; a
started study says its estimate; and a running study of 24,000 points is read fast, its page's
every poll counting its points in the database instead of reading them."""

from __future__ import annotations

import dataclasses
import random
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sqlmodel import Session

from backend.db.engine import make_engine
from backend.db.migrate import upgrade_head
from backend.db.models import utc_now
from backend.db.study_models import Study
from backend.runconfig.resolve import NoLookups, ServiceDefaults
from backend.studies import plan, store
from backend.studies.execute import PointOutcome
from backend.studies.spec import StudySpec

if TYPE_CHECKING:
    from harness import Service, ServiceFactory


def _grid(stiffness: int, damping: int, duration_s: float, objects: list[str]) -> dict[str, Any]:
    space = {
        "stiffness_n_per_m": {"low": 200, "high": 3000, "steps": stiffness},
        "damping_n_s_per_m": {"low": 50, "high": 300, "steps": damping},
    }
    return {"space": space, "objects": objects, "base": {"duration_s": duration_s}}


def test_a_study_this_service_would_run_for_hours_is_refused_with_its_estimate(
    service: Service,
) -> None:
    """99,001 points of 280 s at 18 Hz (499 M steps) were taken: 0 points in 127 s, 2.45 GB of
    processes, 200 MB more database."""
    size = service.db_path.stat().st_size
    started = time.monotonic()
    response = service.client.post("/api/studies", json=_grid(990, 100, 280.0, ["gelatin-round"]))
    took_s = time.monotonic() - started
    assert response.status_code == 422, response.text
    (item,) = response.json()["detail"]
    assert item["loc"] == ["body", "space"]
    assert (
        "99001 points x 5040 steps = 499 M control steps, about 1.8 h on 2 workers" in item["msg"]
    )
    assert "ANTRUM_STUDY_MAX_S" in item["msg"] and "MB a study may store" in item["msg"]
    assert took_s < 5.0  # answered from the spec: nothing is planned
    assert service.client.get("/api/studies").json()["count"] == 0
    assert service.db_path.stat().st_size - size < 1e6


def test_a_dry_run_answers_the_estimate_and_a_started_study_says_it(service: Service) -> None:
    body = _grid(2, 1, 25.0, ["gelatin-round"])
    dry = service.client.post("/api/studies", params={"dry_run": "true"}, json=body)
    assert dry.status_code == 200, dry.text
    estimate = dry.json()
    assert (estimate["n_points"], estimate["steps_per_point"], estimate["workers"]) == (3, 450, 2)
    assert estimate["total_steps"] == 1350 and estimate["fits"] and estimate["expected_s"] > 0
    assert estimate["max_s"] == 900.0 and estimate["stored_bytes"] > 0
    assert service.client.get("/api/studies").json()["count"] == 0  # nothing stored or started
    created = service.client.post("/api/studies", json=body)
    assert created.status_code == 201, created.text
    assert created.json()["estimate"] == estimate
    done = service.wait_study(created.json()["id"], timeout_s=120.0)
    assert done["estimate"] == estimate and done["summary"]["progress"]["done"] == 3
    document = service.client.get("/openapi.json").json()
    post = document["paths"]["/api/studies"]["post"]
    assert "dry_run" in {p["name"] for p in post["parameters"]}
    assert "fits" in document["components"]["schemas"]["StudyEstimate"]["properties"]


def _running_study(path: Path, n_stiffness: int) -> int:
    """A database holding a study `antrum study` runs (owner cli: the service leaves it be)
    of 2 x (1 + 50 n_stiffness) planned points, half of them done."""
    url = f"sqlite:///{path}"
    upgrade_head(url)
    engine = make_engine(url)
    spec = StudySpec.model_validate(_grid(n_stiffness, 50, 25.0, ["gelatin-round", "balloon"]))
    defaults = dataclasses.asdict(ServiceDefaults())
    row = Study(spec=spec.to_dict(), defaults=defaults, n_points=spec.n_points, owner="cli",
                status="running", started_at=utc_now())  # fmt: skip
    with Session(engine) as session:
        study_id = store.create_study(session, study=row).id
    assert study_id is not None
    scenarios = plan.scenarios(spec)
    config = plan.point_config(spec, scenarios[0], None, ServiceDefaults(), NoLookups()).to_dict()
    rows = [{"point_index": s.index, "candidate": None, "scenario": s.index, "params": None,
             "config": config} for s in scenarios]  # fmt: skip
    for c, params in enumerate(plan.grid_candidates(spec.space)):
        for s in scenarios:
            index = plan.candidate_index(spec, c, s.index)
            rows.append({"point_index": index, "candidate": c, "scenario": s.index,
                         "params": params, "config": config})  # fmt: skip
    rng = random.Random(5)
    outcomes = []
    for r in rows[: len(rows) // 2]:
        metrics = {"mean_force_n": rng.uniform(0.1, 1.0), "peak_force_n": rng.uniform(1.0, 2.0),
                   "tracking_rms_m": rng.uniform(1e-4, 1e-3)}  # fmt: skip
        outcome = PointOutcome(r["point_index"], "done", metrics=metrics, force_threshold_n=0.4,
                               cpu_s=0.02, sim_s=25.0)  # fmt: skip
        outcomes.append((outcome, (0.5, 1.5, 0.4)))
    with engine.begin() as conn:
        store.insert_points(conn, study_id=study_id, rows=rows)
        store.record_outcomes(conn, study_id=study_id, outcomes=outcomes)
    engine.dispose()
    return study_id


def test_a_running_study_of_24000_points_is_read_fast(
    service_factory: ServiceFactory, tmp_path: Path
) -> None:
    """Each GET read every point as an object and summarised them all (5.6 s for 99,000); now
    its progress is counted by the database and its report made at most every few seconds."""
    study_id = _running_study(tmp_path / "big.db", 240)
    service = service_factory(db_name="big.db")
    started = time.monotonic()
    first = service.client.get(f"/api/studies/{study_id}")
    first_s = time.monotonic() - started
    assert first.status_code == 200, first.text
    summary = first.json()["summary"]
    assert summary["progress"]["counts"] == {"done": 12001, "pending": 12001}
    assert len(summary["groups"]["all objects"]["candidates"]) == 12000
    assert first.json()["estimate"]["n_points"] == 24002
    polls = []
    for _ in range(5):  # the page's polls of a running study
        started = time.monotonic()
        again = service.client.get(f"/api/studies/{study_id}")
        polls.append(time.monotonic() - started)
        assert again.json()["summary"]["progress"]["done"] == 12001
    assert first_s < 6.0, first_s  # about 1 s on this machine, loaded
    assert max(polls) < 1.0, polls  # about 0.05 s
