"""Stored rows the database tests start from (a migrated database, the one run factory), and a
run's samples read straight from a service's database file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from sqlalchemy import Engine, create_engine
from sqlmodel import Session

from backend.db import crud
from backend.db.engine import make_engine
from backend.db.migrate import upgrade_head
from backend.db.models import Run
from backend.storage import run_samples
from backend.storage.layout import SAMPLE_FIELDS


def migrated_engine(path: Path) -> Engine:
    """The service's engine on a new SQLite file at `path`, migrated to head by Alembic."""
    url = f"sqlite:///{path}"
    upgrade_head(url)
    return make_engine(url)


def new_run(engine: Engine, status: str = "running") -> int:
    """A run row (no object, custom mode) with `status`; its id."""
    with Session(engine) as session:
        run = crud.create_run(session, run=Run(object="none", mode="custom", status=status))
        assert run.id is not None
        return run.id


def read_samples(
    db_path: Path, run_id: int
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """(steps, t_s, fields) of a run straight from a database file, opened read-only."""
    engine = create_engine(f"sqlite:///file:{db_path}?mode=ro&uri=true")
    try:
        with engine.connect() as conn:
            return run_samples.read_samples(conn, run_id=run_id)
    finally:
        engine.dispose()


def assert_same_samples(db_path: Path, source_id: int, replay_id: int) -> None:
    """Two runs stored the same samples, bit for bit: every step, time and signal."""
    steps_a, t_a, a = read_samples(db_path, source_id)
    steps_b, t_b, b = read_samples(db_path, replay_id)
    assert steps_a.size > 0
    np.testing.assert_array_equal(steps_a, steps_b)
    np.testing.assert_array_equal(t_a, t_b)
    for name in SAMPLE_FIELDS:
        assert np.array_equal(a[name], b[name]), f"{name} differs"
