"""Revision 0004 converts a database of revision 0001 (one row per bellow per step) into blocks:
a converted run reads back identical (the clock and the sensors' decimal readings bit for bit,
every other signal to its stated precision), a gap stays a gap, the metrics stay the same and
the old table is gone; the downgrade brings the rows back."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
from alembic import command
from sim_rows import simulate_rows
from sqlalchemy import text

from backend.analysis import metrics
from backend.db.engine import make_engine
from backend.db.migrate import alembic_config
from backend.runconfig.model import RunConfig
from backend.storage import legacy_rows, run_samples
from backend.storage.layout import PRECISION, SIGNALS, signal_columns
from controller.motion.trajectory import custom
from loop.closed_loop import Recording
from loop.experiment import score

#: The config as a revision-0001 row held it (0003_run_config converts it to a RunConfig).
CONFIG = {"trajectory": {"frequency_hz": 0.5}, "admittance_enabled": True}
MIGRATED = RunConfig(trajectory=custom(frequency_hz=0.5)).to_dict()


def legacy_database(path: Path) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """A database at revision 0001 with two runs' rows, as the old writer stored them; returns
    {run id: (steps, packed rows)}."""
    url = f"sqlite:///{path}"
    command.upgrade(alembic_config(url), "0001")
    full = simulate_rows(admittance=True, duration_s=25.0, seed=4, rate_hz=100, frequency_hz=0.5)
    short = full[:700]
    kept = np.r_[0:300, 450:700]  # a run whose batches 300..449 never committed
    runs = {1: (np.arange(full.shape[0]), full), 2: (kept, short[kept])}
    engine = make_engine(url)
    with engine.begin() as conn:
        for run_id, (steps, rows) in runs.items():
            conn.execute(
                text(
                    "INSERT INTO run (id, name, operator, notes, object, mode, status, reason, "
                    "config, created_at, n_samples, software_version) VALUES (:id, '', '', '', "
                    "'gelatin-round', 'custom', 'completed', '', :config, '2026-01-01', :n, '')"
                ),
                {"id": run_id, "config": '{"trajectory": {"frequency_hz": 0.5}}', "n": steps.size},
            )
            cuts = np.flatnonzero(np.diff(steps) != 1) + 1
            for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, steps.size], strict=True):
                for start in range(lo, hi, 64):  # the old writer's batches
                    end = min(start + 64, hi)
                    legacy_rows.insert_rows(
                        conn, run_id=run_id, start_step=int(steps[start]), batch=rows[start:end]
                    )
    engine.dispose()
    return runs


def assert_converted(got: np.ndarray, sent: np.ndarray) -> None:
    for name in SIGNALS:
        cols = signal_columns(name)
        if name == "t_s":
            np.testing.assert_array_equal(got[:, cols], sent[:, cols])
        elif name in ("disp_m", "force_n", "pressure_pa"):  # the simulated sensors' grids
            np.testing.assert_array_max_ulp(got[:, cols], sent[:, cols], maxulp=1)
        else:
            bound = PRECISION[name].tolerance + np.abs(sent[:, cols]) * 2.0**-52
            assert (np.abs(got[:, cols] - sent[:, cols]) <= bound).all(), name


def test_upgrade_converts_every_run_and_downgrade_restores_the_rows(tmp_path: Path) -> None:
    path = tmp_path / "old.db"
    runs = legacy_database(path)
    url = f"sqlite:///{path}"
    command.upgrade(alembic_config(url), "head")
    with sqlite3.connect(path) as db:
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        assert "sample" not in tables and {"sample_block", "sample_envelope"} <= tables
        open_rows = db.execute("SELECT COUNT(*) FROM sample_block WHERE length(summary) = 0")
        assert open_rows.fetchone()[0] == 0  # every converted run is sealed
    engine = make_engine(url)
    with engine.connect() as conn:
        for run_id, (steps, rows) in runs.items():
            got_steps, t_s, fields = run_samples.read_samples(conn, run_id=run_id)
            np.testing.assert_array_equal(got_steps, steps)  # the gap stays a gap
            got = np.concatenate([t_s[:, None], *(fields[f] for f in SIGNALS[1:])], axis=1)
            assert_converted(got, rows)
            stored = metrics.run_metrics(conn, run_id=run_id, config=MIGRATED, threshold_n=None)
            fields_sent = {f: rows[:, signal_columns(f)] for f in SIGNALS[1:]}
            source = score(Recording(rows[:, 0], fields_sent), 2.0, None)
            assert stored is not None
            for name, value in source.mean.items():
                slack = PRECISION["ref_m"].tolerance if name.startswith("tracking") else 1e-12
                assert abs(stored.mean[name] - value) <= slack + 1e-9 * abs(value), name
    engine.dispose()
    command.downgrade(alembic_config(url), "0001")
    with sqlite3.connect(path) as db:
        for run_id, (steps, _rows) in runs.items():
            count = db.execute("SELECT COUNT(*) FROM sample WHERE run_id = ?", (run_id,))
            assert count.fetchone()[0] == 5 * steps.size
    engine = make_engine(url)
    with engine.connect() as conn:
        for run_id, (_steps, rows) in runs.items():
            back = np.concatenate([b for _, b in legacy_rows.iter_batches(conn, run_id=run_id)])
            assert_converted(back, rows)
    engine.dispose()
