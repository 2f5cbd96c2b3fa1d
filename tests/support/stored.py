"""Stored rows the database tests start from: a migrated database and the one run factory."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import Engine
from sqlmodel import Session

from backend.db import crud
from backend.db.engine import make_engine
from backend.db.migrate import upgrade_head
from backend.db.models import Run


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
