"""The -shm check keeps SQLite's locks: SQLite holds a shared POSIX lock on the -shm file's
"dead man switch" byte while a connection uses it, and a process that finds that byte unlocked
takes itself for the first user, truncates -shm and so faults every other process's mapping
(SIGBUS). Closing any descriptor of a file drops all of a process's POSIX locks on it, so the
check must never open the file. Asked from another process with F_GETLK, as SQLite asks."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from sqlalchemy import text

from backend.db.engine import check_shm, guard_shm, make_writer_engine

#: SQLite's unix VFS: the dead-man-switch lock byte of the -shm file (os_unix.c, UNIX_SHM_DMS).
SHM_DMS_OFFSET = 128

_PROBE = """
import fcntl, os, struct, sys
fd = os.open(sys.argv[1], os.O_RDWR)
probe = struct.pack("hhqqi", fcntl.F_WRLCK, 0, int(sys.argv[2]), 1, 0)
kind = struct.unpack("hhqqi", fcntl.fcntl(fd, fcntl.F_GETLK, probe))[0]
print("unlocked" if kind == fcntl.F_UNLCK else "locked")
"""


def dms_state(shm: Path) -> str:
    """'locked' when some other process holds a lock on the -shm's DMS byte."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, str(shm), str(SHM_DMS_OFFSET)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    return out.stdout.strip()


def test_the_shm_check_leaves_sqlites_lock_in_place(tmp_path: Path) -> None:
    db = tmp_path / "antrum.db"
    engine = make_writer_engine(f"sqlite:///{db}")
    try:
        with engine.begin() as conn:
            conn.execute(text("CREATE TABLE t (x INTEGER)"))
            conn.execute(text("INSERT INTO t VALUES (1)"))
        with engine.connect() as conn:  # a connection in use: its lock must stay
            conn.execute(text("SELECT x FROM t")).all()
            shm = db.with_name(db.name + "-shm")
            assert dms_state(shm) == "locked"
            for _ in range(3):
                check_shm(db)
                guard_shm(engine)
            assert dms_state(shm) == "locked"
    finally:
        engine.dispose()


def _make_read_only(path: Path) -> list[str]:
    """chattr +i (stops root too) where the filesystem takes it, else chmod; the undo command."""
    frozen = os.geteuid() == 0 and subprocess.run(["chattr", "+i", str(path)], check=False)
    if frozen and frozen.returncode == 0:
        return ["chattr", "-i", str(path)]
    path.chmod(0o444)
    return ["chmod", "644", str(path)]


def test_a_read_only_shm_is_refused_without_opening_it(tmp_path: Path) -> None:
    db = tmp_path / "antrum.db"
    shm = db.with_name(db.name + "-shm")
    shm.write_bytes(b"\0" * 32768)
    undo = _make_read_only(shm)
    try:
        if os.access(shm, os.W_OK):
            pytest.skip("this user can write a read-only file and chattr is not available")
        with pytest.raises(sqlite3.OperationalError, match="not writable"):
            check_shm(db)
    finally:
        subprocess.run(undo, check=True)
    check_shm(db)  # writable again: no error
