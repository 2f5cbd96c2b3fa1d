"""The sample writer against a real SQLite file: it journals what a locked database refuses and
replays it once the lock is gone (no restart), replays a journal left by a previous process,
and when neither the database nor the journal can keep a batch it records a gap, marks the run
incomplete and asks for the run to be aborted, once."""

from __future__ import annotations

import sqlite3
import time
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import Engine
from sqlmodel import Session
from stored import new_run

from backend.db import crud
from backend.db.engine import make_writer_engine
from backend.db.migrate import upgrade_head
from backend.runs.run_end import store_end
from backend.storage.journal import Journal, encode_record
from backend.storage.write_ops import EndOp, EventOp
from backend.storage.writer import SampleWriter
from backend.worker.messages import BATCH_COLUMNS


@pytest.fixture
def db(tmp_path: Path) -> tuple[Engine, Path]:
    path = tmp_path / "w.db"
    upgrade_head(f"sqlite:///{path}")
    return make_writer_engine(f"sqlite:///{path}"), path


def batch(start: int, k: int = 10) -> np.ndarray:
    out = np.zeros((k, BATCH_COLUMNS))
    out[:, 0] = np.arange(start, start + k) * 0.02
    return out


def stored_steps(path: Path, run_id: int) -> list[int]:
    """Every step stored for the run, from its blocks (each row holds n_steps from start_step)."""
    with sqlite3.connect(path) as conn:
        rows = conn.execute(
            "SELECT start_step, n_steps FROM sample_block WHERE run_id = ? ORDER BY start_step",
            (run_id,),
        )
        return sorted({s for start, n in rows for s in range(start, start + n)})


def test_a_locked_database_is_journaled_then_replayed(db: tuple[Engine, Path]) -> None:
    engine, path = db
    run_id = new_run(engine)
    journal = Journal(path.with_name("w.db.journal"))
    writer = SampleWriter(engine, journal, end_run=store_end, retry_s=0.2)
    writer.put_samples(run_id, 0, batch(0))
    assert writer.flush()
    locker = sqlite3.connect(path, isolation_level=None)
    locker.execute("BEGIN IMMEDIATE")  # another process holds the write lock
    for start in (10, 20, 30):
        writer.put_samples(run_id, start, batch(start))
    writer.put(EventOp(kind="note", message="written during the lock", run_id=run_id))
    writer.put(EndOp(run_id, "completed", "", steps=40))
    assert writer.flush(timeout_s=10)
    assert writer.stats()["state"] == "journaling" and journal.pending()
    locker.execute("ROLLBACK")
    locker.close()
    deadline = time.monotonic() + 10
    while writer.stats()["state"] != "ok" and time.monotonic() < deadline:
        writer.flush(timeout_s=1)
        time.sleep(0.05)
    writer.close()
    assert stored_steps(path, run_id) == list(range(40))
    with Session(engine) as session:
        run = crud.get_run(session, run_id=run_id)
        assert run is not None and run.status == "completed" and run.n_samples == 40
        assert not run.data_incomplete
        assert [e.kind for e in crud.list_events(session, run_id=run_id)] == ["note"]
    assert not journal.pending() and writer.lost_steps == 0


def test_a_journal_left_behind_is_replayed_at_start_and_a_torn_tail_ignored(
    db: tuple[Engine, Path],
) -> None:
    engine, path = db
    run_id = new_run(engine)
    journal = Journal(path.with_name("w.db.journal"))
    journal.append({"op": "samples", "run_id": run_id, "start_step": 0}, batch(0))
    journal.append({"op": "samples", "run_id": run_id, "start_step": 10}, batch(10))
    torn = encode_record({"op": "samples", "run_id": run_id, "start_step": 20}, batch(20))
    with journal.path.open("ab") as f:
        f.write(torn[: len(torn) // 2])  # the previous server died mid-append
    writer = SampleWriter(engine, journal, end_run=store_end)
    assert writer.replay_now()
    writer.close()
    assert stored_steps(path, run_id) == list(range(20))
    assert journal.torn == 1 and not journal.path.exists()


def test_nowhere_to_keep_samples_records_a_gap_and_aborts_once(db: tuple[Engine, Path]) -> None:
    engine, path = db
    run_id = new_run(engine)
    journal = Journal(path.parent / "missing-folder" / "w.db.journal")  # cannot be created
    lost: list[tuple[int, str]] = []
    writer = SampleWriter(
        engine, journal, end_run=store_end, on_lost=lambda r, why: lost.append((r, why)),
        retry_s=0.2,
    )  # fmt: skip
    writer.put_samples(run_id, 0, batch(0))
    assert writer.flush()
    locker = sqlite3.connect(path, isolation_level=None)
    locker.execute("BEGIN IMMEDIATE")
    writer.put_samples(run_id, 10, batch(10))
    writer.put_samples(run_id, 20, batch(20))
    writer.put(EndOp(run_id, "aborted", "samples could not be stored", steps=30))
    assert writer.flush(timeout_s=10)
    locker.execute("ROLLBACK")
    locker.close()
    deadline = time.monotonic() + 10
    while writer.stats()["state"] != "ok" and time.monotonic() < deadline:
        writer.flush(timeout_s=1)
        time.sleep(0.05)
    writer.close()
    assert len(lost) == 1 and lost[0][0] == run_id and "journal" in lost[0][1]
    assert stored_steps(path, run_id) == list(range(10)) and writer.lost_steps == 20
    with Session(engine) as session:
        run = crud.get_run(session, run_id=run_id)
        (gap,) = [e for e in crud.list_events(session, run_id=run_id) if e.kind == "gap"]
    assert run is not None and run.status == "aborted" and run.data_incomplete
    assert "data incomplete: 10 of 30 steps stored" in run.reason
    assert gap.data is not None and (gap.data["first_step"], gap.data["last_step"]) == (10, 29)
