"""The SQLAlchemy engine: SQLite in WAL mode with foreign keys and a busy timeout.

WAL lets the request handlers read while the sample writer commits; `busy_timeout` makes a
writer wait for another instead of failing with "database is locked"; foreign keys are off by
default in SQLite and must be switched on per connection (they cascade a run's deletion).
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import Engine, create_engine, event

from backend.settings import ensure_database_folder

BUSY_TIMEOUT_MS = 10_000


def _on_connect(dbapi_connection: Any, _record: Any) -> None:
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute(f"PRAGMA busy_timeout={BUSY_TIMEOUT_MS}")
    # NORMAL is durable across a process crash in WAL mode (only a power cut can lose the last
    # commits), and it keeps a commit per batch cheap.
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.close()


def make_engine(database_url: str) -> Engine:
    """Engine for `database_url`; the SQLite file's folder is created if missing."""
    ensure_database_folder(database_url)
    is_sqlite = database_url.startswith("sqlite")
    connect_args = (
        {"check_same_thread": False, "timeout": BUSY_TIMEOUT_MS / 1000} if is_sqlite else {}
    )
    engine = create_engine(database_url, connect_args=connect_args)
    if is_sqlite:
        event.listen(engine, "connect", _on_connect)
    return engine
