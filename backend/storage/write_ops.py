"""What the sample writer stores, as values: each operation applies itself to the database in
one transaction and turns into (and back from) a journal record.

SamplesOp: a packed batch of steps; EventOp: one event (its wall time fixed when it happened,
not when it was finally stored); RunUpdateOp: column values of a run; EndOp: a run's end
(status, reason, steps the worker produced), stored by the service's `end_run` callable, which
also computes the metrics from the samples stored before it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Engine
from sqlmodel import Session

from backend.db import crud
from backend.db.engine import guard_shm
from backend.db.models import utc_now
from backend.storage import run_samples

_DATETIME_COLUMNS = ("started_at", "ended_at")


@dataclass(frozen=True)
class SamplesOp:
    run_id: int
    start_step: int
    batch: NDArray[np.float64]

    @property
    def steps(self) -> int:
        return int(self.batch.shape[0])


@dataclass(frozen=True, kw_only=True)
class EventOp:
    """An event to store. Fields in the Event table's order, keyword-only so that no call can
    swap the run time and the run id."""

    t_s: float | None = None
    kind: str
    message: str
    run_id: int | None
    data: dict[str, Any] | None = None
    wall_time: datetime = field(default_factory=utc_now)


@dataclass(frozen=True)
class RunUpdateOp:
    run_id: int
    values: dict[str, Any]


@dataclass(frozen=True)
class EndOp:
    run_id: int
    status: str
    reason: str
    steps: int | None = None  # what the worker produced (None: unknown, it died)
    ended_at: datetime | None = None  # when it ended (None: when stored)


WriteOp = SamplesOp | EventOp | RunUpdateOp | EndOp
EndRun = Callable[[Session, EndOp], None]


def apply(engine: Engine, op: WriteOp, end_run: EndRun) -> int:
    """Store op in one transaction; returns the sample rows inserted (0 for other ops).
    A -shm file that cannot be written is an OperationalError before SQLite touches it."""
    guard_shm(engine)
    match op:
        case SamplesOp():
            with engine.begin() as conn:
                return run_samples.insert_samples(
                    conn, run_id=op.run_id, start_step=op.start_step, batch=op.batch
                )
        case EventOp():
            with Session(engine) as session:
                crud.add_event(
                    session,
                    t_s=op.t_s,
                    kind=op.kind,
                    message=op.message,
                    run_id=op.run_id,
                    data=op.data,
                    wall_time=op.wall_time,
                )
        case RunUpdateOp():
            with Session(engine) as session:
                crud.update_run(session, run_id=op.run_id, **op.values)
        case EndOp():
            with Session(engine) as session:
                end_run(session, op)
    return 0


def to_record(op: WriteOp) -> tuple[dict[str, Any], NDArray[np.float64] | None]:
    """(JSON header, batch or None) of a journal record."""
    match op:
        case SamplesOp():
            return {"op": "samples", "run_id": op.run_id, "start_step": op.start_step}, op.batch
        case EventOp():
            header = {
                "op": "event",
                "t_s": op.t_s,
                "kind": op.kind,
                "message": op.message,
                "run_id": op.run_id,
                "data": op.data,
                "wall_time": op.wall_time.isoformat(),
            }
            return header, None
        case RunUpdateOp():
            values = {
                k: v.isoformat() if isinstance(v, datetime) else v for k, v in op.values.items()
            }
            return {"op": "run", "run_id": op.run_id, "values": values}, None
        case EndOp():
            header = {"op": "end", "run_id": op.run_id, "status": op.status, "reason": op.reason}
            ended = None if op.ended_at is None else op.ended_at.isoformat()
            return {**header, "steps": op.steps, "ended_at": ended}, None


def from_record(header: dict[str, Any], batch: NDArray[np.float64] | None) -> WriteOp:
    kind = header["op"]
    if kind == "samples":
        assert batch is not None, "a samples record carries its batch"
        return SamplesOp(int(header["run_id"]), int(header["start_step"]), batch)
    if kind == "event":
        return EventOp(
            t_s=header["t_s"],
            kind=header["kind"],
            message=header["message"],
            run_id=header["run_id"],
            data=header["data"],
            wall_time=datetime.fromisoformat(header["wall_time"]),
        )
    if kind == "run":
        values = dict(header["values"])
        for name in _DATETIME_COLUMNS:
            if isinstance(values.get(name), str):
                values[name] = datetime.fromisoformat(values[name])
        return RunUpdateOp(int(header["run_id"]), values)
    if kind == "end":
        ended = header.get("ended_at")
        return EndOp(
            int(header["run_id"]),
            header["status"],
            header["reason"],
            header["steps"],
            None if ended is None else datetime.fromisoformat(ended),
        )
    raise ValueError(f"journal: unknown record kind {kind!r}")
