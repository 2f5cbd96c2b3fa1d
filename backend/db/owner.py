"""One server per database: `antrum serve` holds an exclusive lock on `<database>.lock` for as
long as it runs, and a second server on the same SQLite file is refused before start-up.

Without it a second server (`make run PORT=8001` in the same clone shares data/antrum.db) took
the first one's live run for a run left live by a dead server, marked it `interrupted` and
computed its metrics on half of it, while the first went on running it. The lock is flock(2)'s:
the kernel drops it when its process ends, a SIGKILL included, so a real crash still leaves the
database free for the next start (which then marks the run interrupted, rightly).
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from backend.settings import sqlite_path


class DatabaseInUseError(RuntimeError):
    """Another running server holds the database."""


def lock_path(database_url: str) -> Path | None:
    path = sqlite_path(database_url)
    return None if path is None else path.with_name(path.name + ".lock")


def hold(database_url: str) -> int | None:
    """Take the database's lock for this process's life; its file descriptor (None for a
    database that is not an SQLite file). DatabaseInUseError names the server that has it."""
    path = lock_path(database_url)
    if path is None:
        return None
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 64).decode(errors="replace").strip() or "unknown"
        os.close(fd)
        raise DatabaseInUseError(
            f"the database {sqlite_path(database_url)} is in use by another antrum serve "
            f"(pid {holder}): stop it, or give this one a database of its own "
            "(--database-url sqlite:///data/other.db, or ANTRUM_DATABASE_URL)"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return fd
