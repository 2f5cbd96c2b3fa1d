"""A study's estimate (points, steps, expected run time, stored bytes) and the refusal of one
this service would not run in its stated time or store; the summary read from the points'
columns and counted by the database, as it is from the points themselves."""

from __future__ import annotations

import dataclasses
import random
from pathlib import Path
from typing import Any

import pytest
from sqlmodel import Session

from backend.db.engine import make_engine
from backend.db.migrate import upgrade_head
from backend.db.models import utc_now
from backend.db.study_models import Study
from backend.runconfig.refusal import split_sentence
from backend.runconfig.resolve import NoLookups, ServiceDefaults
from backend.studies import plan, store, summary
from backend.studies.estimate import (
    MAX_STORED_BYTES,
    PLAN_S,
    SIM_CPU_S,
    START_S,
    STEP_CPU_S,
    STORED_BYTES,
    check_size,
    estimate,
)
from backend.studies.execute import PointOutcome
from backend.studies.spec import StudySpec


def grid(stiffness: int, damping: int, duration_s: float, **extra: Any) -> StudySpec:
    space = {
        "stiffness_n_per_m": {"low": 200, "high": 3000, "steps": stiffness},
        "damping_n_s_per_m": {"low": 50, "high": 300, "steps": damping},
    }
    return StudySpec.model_validate({"space": space, "base": {"duration_s": duration_s}} | extra)


def test_the_estimate_counts_points_steps_time_and_bytes() -> None:
    spec = grid(10, 5, 60.0, objects=["gelatin-round", "balloon"])
    found = estimate(spec, workers=2, max_s=900.0)
    assert (found.n_points, found.n_scenarios, found.n_candidates) == (102, 2, 50)
    assert found.steps_per_point == 1080 and found.total_steps == 102 * 1080  # 60 s at 18 Hz
    per_point = 1080 * STEP_CPU_S + 60.0 * SIM_CPU_S
    assert found.expected_s == pytest.approx(START_S + 102 * (PLAN_S + per_point / 2))
    assert found.stored_bytes == 102 * STORED_BYTES and found.fits
    assert estimate(spec, workers=1, max_s=900.0).expected_s > found.expected_s


def test_the_study_that_ran_for_hours_is_refused_with_its_estimate_naming_space() -> None:
    """99,001 points of 280 s at 18 Hz: 499 M control steps, about 1.8 h on 2 workers."""
    spec = grid(990, 100, 280.0)
    assert spec.n_points == 99_001
    with pytest.raises(ValueError) as refused:
        check_size(spec, workers=2, max_s=900.0)
    path, words = split_sentence(str(refused.value))
    assert path == ["space"]
    assert "99001 points x 5040 steps = 499 M control steps" in words
    assert "1.8 h on 2 workers" in words and "ANTRUM_STUDY_MAX_S" in words
    assert "208 MB in the database" in words and "more than the 50 MB" in words


def test_the_limit_is_the_setting_and_a_drawn_search_names_its_count() -> None:
    spec = grid(100, 50, 280.0, objects=["gelatin-round", "gelatin-irregular"])  # ~11 min
    assert check_size(spec, workers=2, max_s=900.0).fits
    with pytest.raises(ValueError, match=r"^space: .* about 11 min on 2 .*: longer than the 10"):
        check_size(spec, workers=2, max_s=600.0)
    drawn = StudySpec.model_validate(
        {
            "space": {"mass_kg": {"low": 1, "high": 20}},
            "search": {"kind": "random", "n_candidates": 90_000},
            "base": {"duration_s": 280.0},
        }
    )
    with pytest.raises(ValueError, match=r"^search\.n_candidates: the study is 90001 points x"):
        check_size(drawn, workers=2, max_s=900.0)


def test_a_study_of_many_cheap_points_is_refused_by_what_it_would_store() -> None:
    spec = StudySpec.model_validate(
        {
            "space": {"stiffness_n_per_m": {"low": 1, "high": 9, "steps": 1000}},
            "seeds": list(range(30)),
            "base": {"duration_s": 0.1, "rate_hz": 10.0},
        }
    )
    found = estimate(spec, workers=2, max_s=900.0)
    assert found.expected_s < 900.0 and found.stored_bytes > MAX_STORED_BYTES  # quick, 63 MB
    assert not found.fits
    with pytest.raises(ValueError, match=r"^space: .* about 63 MB .*: more than the 50 MB a study"):
        check_size(spec, workers=2, max_s=900.0)


def _study_db(tmp_path: Path, spec: StudySpec, done: int) -> tuple[Any, int, list[dict[str, Any]]]:
    """A database with `spec` planned as the runner plans it and its first `done` points done."""
    url = f"sqlite:///{tmp_path / 'study.db'}"
    upgrade_head(url)
    engine = make_engine(url)
    defaults = dataclasses.asdict(ServiceDefaults())
    row = Study(spec=spec.to_dict(), defaults=defaults, n_points=spec.n_points, status="running",
                started_at=utc_now())  # fmt: skip
    with Session(engine) as session:
        study_id = store.create_study(session, study=row).id
    assert study_id is not None
    scenarios = plan.scenarios(spec)
    rows = []
    candidates = [(-1, None), *enumerate(plan.grid_candidates(spec.space))]
    for c, params in candidates:
        for s in scenarios:
            config = plan.point_config(spec, s, params, ServiceDefaults(), NoLookups())
            index = s.index if c < 0 else plan.candidate_index(spec, c, s.index)
            rows.append({"point_index": index, "candidate": None if c < 0 else c,
                         "scenario": s.index, "generation": None, "params": params,
                         "config": config.to_dict()})  # fmt: skip
    with engine.begin() as conn:
        store.insert_points(conn, study_id=study_id, rows=rows)
    rng = random.Random(3)
    outcomes = []
    for r in sorted(rows, key=lambda r: r["point_index"])[:done]:
        metrics = {"mean_force_n": rng.uniform(0.1, 1.0), "peak_force_n": rng.uniform(1.0, 2.0),
                   "tracking_rms_m": rng.uniform(1e-4, 1e-3)}  # fmt: skip
        outcome = PointOutcome(
            r["point_index"], "done", metrics=metrics, force_threshold_n=0.4,
            batched=r["point_index"] % 7 != 0, cpu_s=0.02, sim_s=25.0,
        )  # fmt: skip
        outcomes.append((outcome, (0.5, 1.5, 0.4)))
    with engine.begin() as conn:
        store.record_outcomes(conn, study_id=study_id, outcomes=outcomes)
    return engine, study_id, rows


def test_a_planned_point_stores_about_stored_bytes(tmp_path: Path) -> None:
    spec = grid(50, 10, 25.0, objects=["gelatin-round", "gelatin-irregular"])
    before = 0
    engine, _, rows = _study_db(tmp_path, spec, done=0)
    engine.dispose()
    size = (tmp_path / "study.db").stat().st_size - before
    per_point = size / len(rows)
    assert 0.6 * STORED_BYTES < per_point < 1.3 * STORED_BYTES, per_point


def test_the_summary_from_columns_and_counts_is_the_summary_from_the_points(
    tmp_path: Path,
) -> None:
    spec = grid(20, 5, 25.0, objects=["gelatin-round", "gelatin-irregular"])
    engine, study_id, rows = _study_db(tmp_path, spec, done=150)
    with Session(engine) as session:
        study = store.get_study(session, study_id=study_id)
        assert study is not None
        points = store.points(session, study_id=study_id, configs=False)
        whole = summary.study_summary(study, points)
        summary._LATEST.clear()
        served = summary.cached_summary(session, study)
    assert {k: v for k, v in served.items() if k != "progress"} == {
        k: v for k, v in whole.items() if k != "progress"
    }
    for key in ("done", "total", "counts", "cpu_s", "simulated_s", "points_run_alone", "note"):
        assert served["progress"][key] == pytest.approx(whole["progress"][key]), key
    assert served["progress"]["counts"] == {"done": 150, "pending": len(rows) - 150}
    assert served["progress"]["points_run_alone"] == sum(1 for i in range(150) if i % 7 == 0)
    engine.dispose()


def test_a_running_studys_report_is_made_again_only_after_refresh_s(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A page polls every second: the report (fronts) of a running study is made at most every
    REFRESH_S, its progress on every read."""
    spec = grid(10, 5, 25.0)
    engine, study_id, _ = _study_db(tmp_path, spec, done=10)
    clock = {"now": 1000.0}
    monkeypatch.setattr(summary.time, "monotonic", lambda: clock["now"])
    made: list[int] = []
    real = summary.report
    monkeypatch.setattr(summary, "report", lambda s, p: made.append(len(p)) or real(s, p))
    summary._LATEST.clear()
    with Session(engine) as session:
        study = store.get_study(session, study_id=study_id)
        assert study is not None
        summary.summary_json(session, study)
        study.n_done += 1  # a point finished
        clock["now"] += summary.REFRESH_S / 2
        summary.summary_json(session, study)
        assert len(made) == 1
        clock["now"] += summary.REFRESH_S
        summary.summary_json(session, study)
        assert len(made) == 2
        summary.summary_json(session, study)  # nothing finished since
        assert len(made) == 2
    engine.dispose()
