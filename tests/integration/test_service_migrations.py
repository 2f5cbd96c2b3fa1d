"""Alembic is the only thing that creates tables, and the models do not drift from it."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
from pathlib import Path

from backend.db.engine import make_engine
from backend.db.migrate import upgrade_head

REPO = Path(__file__).resolve().parents[2]


def test_upgrade_head_then_alembic_check_finds_no_drift(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path}/nested/antrum.db"
    upgrade_head(url)  # also creates the missing folder
    with sqlite3.connect(tmp_path / "nested" / "antrum.db") as conn:
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        indexes = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='index'")}
    assert {"run", "sample_block", "sample_envelope", "event", "calibration"} <= tables
    assert "alembic_version" in tables and "sample" not in tables
    assert "ix_run_status" in indexes
    result = subprocess.run(
        [sys.executable, "-m", "alembic", "-x", f"url={url}", "check"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "No new upgrade operations detected" in result.stdout + result.stderr


def test_engine_turns_on_wal_foreign_keys_and_busy_timeout(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path}/a.db"
    upgrade_head(url)
    engine = make_engine(url)
    with engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() == 10_000
    engine.dispose()
