"""The single sample writer: one thread that inserts packed batches, one transaction each.

Everything that must happen after a run's samples are committed (its events, its final status
and metrics) is queued here too as a callable, so it runs in order after those samples. The queue
is unbounded on purpose: the worker's pipe must never back up into the control loop; if the
disk is slower than the loop, memory grows instead (the benchmark shows ingest far above any
loop rate).
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Engine

from backend.db import crud

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class _Batch:
    run_id: int
    start_step: int
    data: NDArray[np.float64]


class SampleWriter:
    """Queue `put(run_id, start_step, batch)`; `call(fn)` runs fn in the writer thread in order."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self._queue: queue.Queue[_Batch | Callable[[], None] | None] = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="sample-writer", daemon=True)
        self.rows_written = 0
        self.errors = 0
        self._thread.start()

    def put(self, run_id: int, start_step: int, data: NDArray[np.float64]) -> None:
        self._queue.put(_Batch(run_id, start_step, data))

    def call(self, fn: Callable[[], None]) -> None:
        self._queue.put(fn)

    def flush(self, timeout_s: float = 30.0) -> bool:
        """Wait until everything queued before this call is done; False on timeout."""
        done = threading.Event()
        self.call(done.set)
        return done.wait(timeout_s)

    def close(self, timeout_s: float = 30.0) -> None:
        self._queue.put(None)
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            try:
                if isinstance(item, _Batch):
                    self._write(item)
                else:
                    item()
            except Exception:  # keep writing later batches; the failure is logged and counted
                self.errors += 1
                log.exception("sample writer: a queued job failed")

    def _write(self, batch: _Batch) -> None:
        with self.engine.begin() as conn:
            self.rows_written += crud.insert_samples(
                conn, run_id=batch.run_id, start_step=batch.start_step, batch=batch.data
            )
