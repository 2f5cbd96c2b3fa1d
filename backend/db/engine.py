"""The SQLAlchemy engines: SQLite in WAL mode with foreign keys and a busy timeout.

WAL lets the request handlers read while the sample writer commits; `busy_timeout` makes a
writer wait for another instead of failing with "database is locked"; foreign keys are off by
default in SQLite and must be switched on per connection (they cascade a run's deletion).

Two engines: the requests' (`make_engine`, no pool: every request opens its own connection,
which costs ~0.1 ms on SQLite, so no number of slow readers can exhaust a pool) and the sample
writer's (`make_writer_engine`: one connection nobody else uses, a short busy timeout so a
locked database sends samples to the journal quickly rather than stalling the queue).
"""

from __future__ import annotations

import os
import sqlite3
from functools import partial
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.exc import OperationalError
from sqlalchemy.pool import NullPool

from backend.settings import ensure_database_folder, sqlite_path

BUSY_TIMEOUT_MS = 10_000
WRITER_BUSY_TIMEOUT_MS = 1_000


def _on_connect(busy_timeout_ms: int, dbapi_connection: Any, _record: Any) -> None:
    check_shm(_database_file(dbapi_connection))
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute(f"PRAGMA busy_timeout={busy_timeout_ms}")
    # NORMAL is durable across a process crash in WAL mode (only a power cut can lose the last
    # commits), and it keeps a commit per batch cheap.
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.close()


def make_engine(database_url: str, *, busy_timeout_ms: int = BUSY_TIMEOUT_MS) -> Engine:
    """Engine for `database_url` (no pooling for SQLite); the file's folder is created."""
    ensure_database_folder(database_url)
    is_sqlite = database_url.startswith("sqlite")
    if not is_sqlite:
        return create_engine(database_url)
    connect_args = {"check_same_thread": False, "timeout": busy_timeout_ms / 1000}
    engine = create_engine(database_url, connect_args=connect_args, poolclass=NullPool)
    event.listen(engine, "connect", partial(_on_connect, busy_timeout_ms))
    return engine


def make_writer_engine(database_url: str) -> Engine:
    """The sample writer's own engine: one pooled connection, re-opened after `dispose()`."""
    ensure_database_folder(database_url)
    if not database_url.startswith("sqlite"):
        return create_engine(database_url, pool_size=1, max_overflow=0)
    connect_args = {"check_same_thread": False, "timeout": WRITER_BUSY_TIMEOUT_MS / 1000}
    engine = create_engine(
        database_url, connect_args=connect_args, pool_size=1, max_overflow=0, pool_timeout=5
    )
    event.listen(engine, "connect", partial(_on_connect, WRITER_BUSY_TIMEOUT_MS))
    return engine


def _database_file(dbapi_connection: Any) -> Path | None:
    for _seq, name, file in dbapi_connection.execute("PRAGMA database_list"):
        if name == "main":
            return Path(file) if file else None
    return None


def check_shm(db_file: Path | None) -> None:
    """Raise sqlite3.OperationalError when the database's -shm file exists but cannot be
    written. SQLite maps -shm and writes into the mapping (readers too, for their read marks):
    a page of a file that became read-only under it (chattr +i, a remount) kills the whole
    process with SIGBUS, no exception and no log line. Asking first turns that into an error
    the caller handles (a 503, or the journal).

    It asks with access(2), which the kernel answers for root too (EPERM for an immutable
    file, EROFS for a read-only mount), and never opens the file: closing any descriptor of a
    file drops every POSIX lock this process holds on it, SQLite's -shm locks included. Without
    them another process opening the database takes itself for the first, truncates -shm and
    the mapping here faults (SIGBUS in the writer, seen after a worker was killed)."""
    if db_file is None:
        return
    shm = db_file.with_name(db_file.name + "-shm")
    # SQLite deletes -shm when the last connection closes and makes it again on the next open,
    # so the file can come and go between two calls: access(2) fails for a file that is not
    # there, and a file made after an `exists` was made writable. Refuse only a file that was
    # there before and after an access(2) that said no.
    if not os.path.lexists(shm) or os.access(shm, os.W_OK) or not os.path.lexists(shm):
        return
    raise sqlite3.OperationalError(f"{shm} is not writable; not touching the database")


def guard_shm(engine: Engine) -> None:
    """check_shm for an engine's SQLite file, as SQLAlchemy's OperationalError."""
    path = sqlite_path(str(engine.url))
    try:
        check_shm(path)
    except sqlite3.OperationalError as exc:
        raise OperationalError("(-shm check)", None, exc) from exc


def dispose_safely(engine: Engine) -> bool:
    """engine.dispose(), unless the -shm file cannot be written: closing SQLite's last
    connection checkpoints and writes into the mapped -shm, which is SIGBUS then. The idle
    connection is kept until the file is writable again. True when disposed."""
    try:
        guard_shm(engine)
    except OperationalError:
        return False
    engine.dispose()
    return True


class StorageNotWritableError(RuntimeError):
    """The database's folder or files cannot be written: the service refuses to start."""


def check_writable(database_url: str) -> None:
    """Refuse to start on an SQLite database we could not write to, before SQLite maps its
    `-shm` file: a read-only or truncated -shm can kill the process with SIGBUS, and a
    read-only database loses every run. Creates the folder when it is missing (as the engine
    would), then opens each existing file for writing (file modes do
    not stop root, so os.access would not tell) and creates and removes a file in the folder.
    """
    path = sqlite_path(database_url)
    if path is None:
        return
    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)  # a fresh clone has no data/ yet
    except OSError as exc:
        raise StorageNotWritableError(
            f"the database folder {folder} does not exist and cannot be created "
            f"({exc.strerror}): create it, or choose another ANTRUM_DATABASE_URL"
        ) from exc
    probe = folder / f".{path.name}.write-probe"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise StorageNotWritableError(
            f"the database folder {folder} is not writable ({exc.strerror}); SQLite needs it "
            "for its -wal and -shm files and the journal: fix its permissions or choose "
            "another ANTRUM_DATABASE_URL"
        ) from exc
    for suffix in ("", "-wal", "-shm", ".journal"):
        name = path.with_name(path.name + suffix)
        if not name.exists():
            continue
        try:
            fd = os.open(name, os.O_RDWR)
            os.close(fd)
        except OSError as exc:
            raise StorageNotWritableError(
                f"{name} is not writable ({exc.strerror}): the service would lose its runs "
                "(and SQLite can crash on a read-only -shm file); fix its permissions or owner"
            ) from exc
