"""The single writer: one thread, its own SQLite connection, and a journal when SQLite refuses.

Everything the worker produces is stored here, in order: sample batches, events, run updates
and each run's end (status and metrics after its samples). The writer's engine is its own (one
connection, a short busy timeout), so no request can starve it. The queue is unbounded on
purpose: the worker's pipe must never back up into the control loop.

When a write fails with an operational error (locked, disk full, read-only, I/O error), the
writer drops its connection (a fresh one recovers from "disk I/O error" after a read-only
spell; not while its -shm file is unwritable, see engine.dispose_safely) and appends that
operation and every later one to the journal (backend.storage.journal);
every `retry_s` it tries to replay the journal, and once that succeeds it writes directly
again. Operations other than samples that the journal refuses too wait in memory. Samples that
neither can keep are lost: the writer records a gap (which steps, why) as a `gap` event, marks
the run `data_incomplete`, and calls `on_lost(run_id, reason)` once per run so the service
vents and aborts it. Nothing is dropped without a log line, a counter and (once the database
takes writes) a stored event.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Engine
from sqlalchemy.exc import DBAPIError, OperationalError

from backend.db.engine import dispose_safely
from backend.storage import write_ops
from backend.storage.journal import Journal
from backend.storage.write_ops import EndOp, EndRun, EventOp, RunUpdateOp, SamplesOp, WriteOp

log = logging.getLogger(__name__)

RETRY_S = 0.5


@dataclass
class Gap:
    """Steps first..last (inclusive) of a run that could not be kept, and why."""

    run_id: int
    first: int
    last: int
    reason: str

    def event(self) -> EventOp:
        n = self.last - self.first + 1
        message = f"steps {self.first}-{self.last} ({n}) were lost: {self.reason}"
        data = {"first_step": self.first, "last_step": self.last, "steps": n}
        return EventOp(
            kind="gap", message=message, run_id=self.run_id, data={**data, "reason": self.reason}
        )


class SampleWriter:
    """put_samples / put_event / put_run / put_end queue an operation; `call(fn)` runs fn in
    the writer thread after everything queued before it."""

    def __init__(
        self,
        engine: Engine,
        journal: Journal | None,
        *,
        end_run: EndRun,
        on_lost: Callable[[int, str], None] | None = None,
        retry_s: float = RETRY_S,
    ) -> None:
        self.engine = engine
        self.journal = journal
        self.end_run = end_run
        self.on_lost = on_lost
        self.retry_s = retry_s
        self._queue: queue.Queue[WriteOp | Callable[[], None] | None] = queue.Queue()
        self._memory: deque[WriteOp] = deque()
        self._deferring = False  # writes go to the journal until a replay succeeds
        self._next_retry_s = 0.0
        self._open_gaps: dict[int, Gap] = {}
        self._aborted: set[int] = set()
        #: Ends of runs the database has not taken yet (journaled or waiting), by run id: what
        #: a read shows instead of the stored `running` until they are stored.
        self._unstored_ends: dict[int, EndOp] = {}
        self.rows_written = 0
        self.errors = 0
        self.journaled = 0
        self.replayed = 0
        self.lost_steps = 0
        self.last_error = ""
        self._thread = threading.Thread(target=self._run, name="sample-writer", daemon=True)
        self._thread.start()

    # -- producers (any thread) ---------------------------------------------------------------

    def put_samples(self, run_id: int, start_step: int, data: NDArray[np.float64]) -> None:
        self._queue.put(SamplesOp(run_id, start_step, data))

    def put(self, op: WriteOp) -> None:
        self._queue.put(op)

    def call(self, fn: Callable[[], None]) -> None:
        self._queue.put(fn)

    def flush(self, timeout_s: float = 30.0) -> bool:
        """Wait until everything queued before this call is handled; False on timeout."""
        done = threading.Event()
        self.call(done.set)
        return done.wait(timeout_s)

    def close(self, timeout_s: float = 30.0) -> None:
        self._queue.put(None)
        self._thread.join(timeout_s)

    def unstored_end(self, run_id: int) -> EndOp | None:
        """How run_id ended, while the database has not taken it yet (else None)."""
        return self._unstored_ends.get(run_id)

    def stats(self) -> dict[str, Any]:
        return {
            "rows_written": self.rows_written,
            "errors": self.errors,
            "state": "journaling" if self._deferring else "ok",
            "journaled": self.journaled,
            "replayed": self.replayed,
            "waiting_in_memory": len(self._memory),
            "lost_steps": self.lost_steps,
            "last_error": self.last_error,
        }

    # -- the thread ---------------------------------------------------------------------------

    def replay_now(self) -> bool:
        """Replay a journal left by a previous server (at start-up, before the thread's first
        job); True when nothing is left waiting."""
        done = threading.Event()
        result: list[bool] = []

        def job() -> None:
            self._deferring = self.journal is not None and self.journal.pending()
            result.append(self._recover() if self._deferring else True)
            done.set()

        self.call(job)
        done.wait(60.0)
        return bool(result and result[0])

    def _run(self) -> None:
        while True:
            timeout = self.retry_s if self._deferring else None
            try:
                item = self._queue.get(timeout=timeout)
            except queue.Empty:
                item = _tick
            if item is None:
                if self._deferring:
                    self._recover()
                return
            if self._deferring and time.monotonic() >= self._next_retry_s:
                self._recover()
            try:
                if callable(item):
                    item()
                else:
                    self._handle(item)
            except Exception:  # keep writing later batches; the failure is logged and counted
                self.errors += 1
                log.exception("sample writer: a queued job failed")

    def _handle(self, op: WriteOp) -> None:
        if isinstance(op, EndOp):
            self._close_gap(op.run_id)
        if not self._deferring:
            try:
                self.rows_written += write_ops.apply(self.engine, op, self.end_run)
                self._stored(op)
                return
            except OperationalError as exc:
                self._refused(exc)
            except DBAPIError as exc:  # will never succeed (a run deleted meanwhile, ...)
                self.errors += 1
                log.error("sample writer: %s dropped: %s", type(op).__name__, exc)
                if isinstance(op, SamplesOp):
                    self._lose(op, f"the database rejected them: {exc.orig}")
                return
        if isinstance(op, EndOp):
            self._unstored_ends[op.run_id] = op
        self._defer(op)

    def _refused(self, exc: OperationalError) -> None:
        self.errors += 1
        self.last_error = str(exc.orig)
        if not self._deferring:
            log.error("database refused a write (%s): journaling until it accepts", exc.orig)
        self._deferring = True
        self._next_retry_s = time.monotonic() + self.retry_s
        dispose_safely(self.engine)  # the next attempt opens a fresh connection

    def _defer(self, op: WriteOp) -> None:
        if self.journal is not None and not (self._memory and not isinstance(op, SamplesOp)):
            try:
                self.journal.append(*write_ops.to_record(op))
                self.journaled += 1
                self._stored(op)
                return
            except OSError as exc:
                journal_error = f"journal: {exc}"
        else:
            journal_error = "journal: not available" if self.journal is None else ""
        if isinstance(op, SamplesOp):
            why = f"the database refused writes ({self.last_error}) and the {journal_error}"
            self._lose(op, why)
        else:
            self._memory.append(op)

    def _recover(self) -> bool:
        """Replay the journal, then what waits in memory; True when all of it is stored."""
        self._next_retry_s = time.monotonic() + self.retry_s
        try:
            if self.journal is not None:
                for offset, header, batch in self.journal.records():
                    op = write_ops.from_record(header, batch)
                    self.rows_written += write_ops.apply(self.engine, op, self.end_run)
                    self.journal.mark_done(offset)
                    self.replayed += 1
                self.journal.reset()
            while self._memory:
                self.rows_written += write_ops.apply(self.engine, self._memory[0], self.end_run)
                self._memory.popleft()
        except OperationalError as exc:
            self.last_error = str(exc.orig)
            dispose_safely(self.engine)
            return False
        except OSError as exc:  # the journal's bookkeeping file: try again later
            self.last_error = f"journal: {exc}"
            return False
        log.warning("database accepts writes again: %d journal records replayed", self.replayed)
        self._deferring = False
        self._unstored_ends.clear()
        return True

    # -- gaps ---------------------------------------------------------------------------------

    def _stored(self, op: WriteOp) -> None:
        if isinstance(op, SamplesOp):
            self._close_gap(op.run_id)

    def _lose(self, op: SamplesOp, reason: str) -> None:
        self.lost_steps += op.steps
        last = op.start_step + op.steps - 1
        gap = self._open_gaps.get(op.run_id)
        if gap is None:
            log.error("run %s: steps from %d lost: %s", op.run_id, op.start_step, reason)
            self._open_gaps[op.run_id] = Gap(op.run_id, op.start_step, last, reason)
        else:
            gap.last = last
        if op.run_id not in self._aborted and self.on_lost is not None:
            self._aborted.add(op.run_id)
            self.on_lost(op.run_id, f"samples could not be stored: {reason}")

    def _close_gap(self, run_id: int) -> None:
        gap = self._open_gaps.pop(run_id, None)
        if gap is not None:
            self._memory.append(gap.event())
            self._memory.append(RunUpdateOp(run_id, {"data_incomplete": True}))
            self._deferring = True  # stored with the next successful replay, in order


def _tick() -> None:
    """A wake-up of the writer thread when nothing was queued (a retry may be due)."""
