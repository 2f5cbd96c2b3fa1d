"""Run the Alembic migrations programmatically (the app at start-up, the tests on a temp file)."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config

from backend.settings import ensure_database_folder

REPO_ROOT = Path(__file__).resolve().parents[2]
MIGRATIONS_DIR = REPO_ROOT / "migrations"


def alembic_config(database_url: str) -> Config:
    """An Alembic config for `database_url` without the ini file (so no logging is reconfigured)."""
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    cfg.set_main_option("sqlalchemy.url", database_url.replace("%", "%%"))
    return cfg


def upgrade_head(database_url: str) -> None:
    """`alembic upgrade head` on `database_url`."""
    ensure_database_folder(database_url)
    command.upgrade(alembic_config(database_url), "head")
