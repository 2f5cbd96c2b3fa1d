"""Metrics from the block summaries and one pass over the force (what run pages and compare use)
equal loop.experiment.score of the whole decoded recording (the definition) on the same
stored runs: simulated runs written through the real sample writer, with the run still open and
after it is sealed, at the run's own threshold and at a shared one; and compare() equals the
comparison done the old way, one full recording per run."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from sim_rows import simulate_rows
from sqlalchemy import Engine
from sqlmodel import Session

from backend.analysis import comparison
from backend.analysis import metrics as service_metrics
from backend.analysis.block_metrics import stored_metrics
from backend.db import crud
from backend.db.models import Run
from backend.runconfig.model import AdmittanceConfig, RunConfig
from backend.runs.run_end import store_end
from backend.storage import run_samples
from backend.storage.writer import SampleWriter
from controller.evaluation.metrics import (
    METRIC_NAMES,
    MetricsWindowError,
    RunMetrics,
    percent_change,
)
from controller.motion.trajectory import custom

RATE_HZ = 100.0
FREQUENCY_HZ = 0.5  # a 2 s period: the kept window starts inside the second block
EXACT = {"peak_force_n", "cycle_freq_hz", "tracking_max_m", "tracking_max_xr_m"}


def simulate(admittance: bool, duration_s: float, seed: int) -> np.ndarray:
    return simulate_rows(
        admittance=admittance,
        duration_s=duration_s,
        seed=seed,
        rate_hz=RATE_HZ,
        frequency_hz=FREQUENCY_HZ,
    )


def config(admittance: bool) -> dict[str, Any]:
    """A stored RunConfig with the wave and the admittance these runs had."""
    return RunConfig(
        trajectory=custom(frequency_hz=FREQUENCY_HZ),
        admittance=AdmittanceConfig(enabled=admittance),
    ).to_dict()


@pytest.fixture(scope="module")
def runs(engine: Engine) -> dict[str, int]:
    """Two runs written batch by batch through the writer thread, left open (not sealed)."""
    ids = {}
    writer = SampleWriter(engine, None, end_run=store_end)
    for label, admittance, duration_s, seed in (("off", False, 35.0, 1), ("on", True, 31.37, 2)):
        rows = simulate(admittance, duration_s, seed)
        with Session(engine) as session:
            run = Run(object="gelatin-round", mode="custom", config=config(admittance))
            ids[label] = crud.create_run(session, run=run).id
        for start in range(0, rows.shape[0], 64):
            writer.put_samples(ids[label], start, rows[start : start + 64])
    assert writer.flush()
    writer.close()
    assert writer.errors == 0
    return ids


def assert_same(fast: RunMetrics, full: RunMetrics) -> None:
    assert fast.force_threshold_n == full.force_threshold_n
    assert fast.hysteresis_n == full.hysteresis_n
    assert fast.window_s == full.window_s
    for name in METRIC_NAMES:
        if name in EXACT:  # maxima and counts: the same samples, the same numbers
            np.testing.assert_array_equal(fast.per_bellow[name], full.per_bellow[name], name)
        else:  # sums added in another order
            np.testing.assert_allclose(fast.per_bellow[name], full.per_bellow[name], rtol=1e-12)
        assert fast.mean[name] == pytest.approx(full.mean[name], rel=1e-12, abs=1e-300), name


@pytest.mark.parametrize("sealed", [False, True], ids=["open", "sealed"])
def test_stored_metrics_equal_score_of_the_recording(
    engine: Engine, runs: dict[str, int], sealed: bool
) -> None:
    if sealed:
        for run_id in runs.values():
            with engine.begin() as conn:
                assert run_samples.seal_samples(conn, run_id=run_id)
    with engine.connect() as conn:
        for label, run_id in runs.items():
            cfg = config(label == "on")
            for threshold in (None, 0.05, 0.0, 0.031):
                fast = stored_metrics(
                    conn, run_id=run_id, period_s=1 / FREQUENCY_HZ, threshold_n=threshold
                )
                full = service_metrics.recording_metrics(
                    conn, run_id=run_id, config=cfg, threshold_n=threshold
                )
                assert fast is not None and full is not None
                assert_same(fast, full)
                assert fast.per_bellow["cycle_freq_hz"].max() > 0  # the gel was squeezed


@pytest.mark.parametrize("order", ["on-off", "off-on"])
def test_compare_equals_comparing_full_recordings(
    engine: Engine, runs: dict[str, int], order: str
) -> None:
    """Whichever run is a, the baseline is the run without admittance, the threshold is its
    own and the change goes from it to the other (the paper's off -> on)."""
    off, on = (runs["off"], config(False)), (runs["on"], config(True))
    with Session(engine) as session:
        run_on, run_off = crud.get_run(session, run_id=on[0]), crud.get_run(session, run_id=off[0])
        assert run_on is not None and run_off is not None
        a, b = (run_on, run_off) if order == "on-off" else (run_off, run_on)
        got = comparison.compare(session, a, b)
    with engine.connect() as conn:
        base = service_metrics.recording_metrics(
            conn, run_id=off[0], config=off[1], threshold_n=None
        )
        assert base is not None
        threshold = base.force_threshold_n
        full_on = service_metrics.recording_metrics(
            conn, run_id=on[0], config=on[1], threshold_n=threshold
        )
    assert full_on is not None
    assert got["baseline"] == off[0] and got["other"] == on[0]
    assert got["force_threshold_n"] == threshold
    assert got["threshold_window_s"] == list(base.window_s)
    assert got["runs"]["baseline"]["label"] == "admittance off"
    assert got["runs"]["other"]["label"] == "admittance on"
    change = percent_change(base.mean, full_on.mean)
    for name in METRIC_NAMES:
        row = got["metrics"][name]
        assert row["baseline"] == pytest.approx(base.mean[name], rel=1e-12)
        assert row["other"] == pytest.approx(full_on.mean[name], rel=1e-12)
        assert (row["a"], row["b"]) == (
            (row["other"], row["baseline"])
            if order == "on-off"
            else (row["baseline"], row["other"])
        )
        assert row["change_pct"] == pytest.approx(change[name], rel=1e-9, abs=1e-12)


def test_a_run_with_non_finite_samples_gets_the_definitions_own_error(engine: Engine) -> None:
    rows = simulate(True, 5.0, 3)
    rows[150, 21] = np.nan  # a force reading of bellow 0
    with Session(engine) as session:
        run_id = crud.create_run(
            session, run=Run(object="none", mode="custom", config=config(True))
        ).id
    with engine.begin() as conn:
        run_samples.insert_samples(conn, run_id=run_id, start_step=0, batch=rows)
    with engine.connect() as conn, pytest.raises(ValueError, match="force_n: every sample"):
        service_metrics.run_metrics(conn, run_id=run_id, config=config(True), threshold_n=None)


def _store(engine: Engine, rows: np.ndarray, admittance: bool) -> int:
    with Session(engine) as session:
        run = Run(object="gelatin-round", mode="custom", config=config(admittance))
        run_id = crud.create_run(session, run=run).id
    assert run_id is not None
    with engine.begin() as conn:
        run_samples.insert_samples(conn, run_id=run_id, start_step=0, batch=rows)
    return run_id


def test_a_run_stopped_early_takes_its_threshold_from_the_metrics_window(engine: Engine) -> None:
    """2.6 periods: the threshold is half the peak bellow-averaged force of the samples the
    metrics keep (after the first period), computed here from the decoded samples."""
    run_id = _store(engine, simulate(False, 2.6 / FREQUENCY_HZ, 5), False)
    with engine.connect() as conn:
        fast = stored_metrics(conn, run_id=run_id, period_s=1 / FREQUENCY_HZ, threshold_n=None)
        full = service_metrics.recording_metrics(
            conn, run_id=run_id, config=config(False), threshold_n=None
        )
        _steps, t_s, fields = run_samples.read_samples(conn, run_id=run_id)
    assert fast is not None and full is not None
    assert_same(fast, full)
    kept = t_s >= t_s[0] + 1 / FREQUENCY_HZ - 1e-9
    assert fast.window_s == (float(t_s[kept][0]), float(t_s[-1]))
    assert fast.force_threshold_n == 0.5 * fields["force_n"][kept].mean(axis=1).max()


def test_a_run_shorter_than_two_cycles_has_no_metrics_and_says_why(engine: Engine) -> None:
    run_id = _store(engine, simulate(True, 1.7 / FREQUENCY_HZ, 6), True)
    with engine.begin() as conn:
        for compute in (
            lambda: stored_metrics(conn, run_id=run_id, period_s=2.0, threshold_n=None),
            lambda: service_metrics.recording_metrics(
                conn, run_id=run_id, config=config(True), threshold_n=0.05
            ),
        ):
            with pytest.raises(MetricsWindowError, match=r"keeps 1\.4 s, less than one full cycle"):
                compute()
        stored = service_metrics.final_metrics(conn, run_id=run_id, config=config(True))
    assert stored is not None and set(stored) == {"unavailable"}
    assert "the run lasted 3.4 s" in stored["unavailable"]
    assert "runs need at least two cycles, 4 s" in stored["unavailable"]
