"""The twin's own process: identifications and re-simulations away from the server and the rig.

A fit or a simulation is seconds of numpy holding the GIL. In the server it would delay every
request behind it (the e-stop's answer among them); in the worker it would occupy the process
that owns the rig. So they run in one spawned process of their own, at lower priority (nice
NICE), one job at a time, and report progress through a queue that a thread of the server reads
into the job's record. A job is a plain function of picklable values (backend.twin.process.tasks);
its `progress` keyword is given a callable (fraction 0..1, text).

If the process dies (killed, out of memory), its jobs fail saying so and the next job starts a
new process.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from backend.process_pool import stop_pool

log = logging.getLogger(__name__)

NICE = 10
#: Finished jobs kept for GET /api/jobs/{id}.
KEEP_JOBS = 200
#: How long closing waits for the progress reader to take its last item (s).
READER_JOIN_S = 2.0

_progress_queue: Any = None
_current_job = ""


def _init(queue: Any, nice: int) -> None:
    global _progress_queue
    _progress_queue = queue
    with contextlib.suppress(OSError):
        os.nice(nice)
    parent = os.getppid()

    def leave_with_the_server() -> None:  # a SIGKILLed server must not leave this behind
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)

    threading.Thread(target=leave_with_the_server, daemon=True).start()


def _report(fraction: float, text: str) -> None:
    if _progress_queue is not None:
        _progress_queue.put((_current_job, float(fraction), text))


def _run(job_id: str, fn: Callable[..., Any], args: tuple[Any, ...]) -> Any:
    global _current_job
    _current_job = job_id
    _report(0.0, "started")
    return fn(*args, progress=_report)


def _warm(progress: Callable[[float, str], None]) -> None:
    """Import what the jobs use, so the first real job does not pay for it."""
    import backend.twin.process.tasks  # noqa: F401


@dataclass
class Job:
    """A job as the API shows it: state queued, running, done or failed; progress 0..1."""

    id: str
    kind: str
    state: str = "queued"
    progress: float = 0.0
    message: str = ""
    result: Any = None
    error: str | None = None
    created_s: float = field(default_factory=time.time)
    done: threading.Event = field(default_factory=threading.Event, repr=False)
    on_done: Callable[[Any], Any] | None = field(default=None, repr=False)

    def public(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "kind": self.kind,
            "state": self.state,
            "progress": self.progress,
            "message": self.message,
            "error": self.error,
            "result": self.result if self.state == "done" else None,
        }


class TwinPool:
    """One spawned process at nice NICE running jobs one at a time (module docstring)."""

    def __init__(self, nice: int = NICE) -> None:
        self._nice = nice
        self._ctx = mp.get_context("spawn")
        #: The progress reports of the twin process (None once closed).
        self._queue: Any = self._ctx.SimpleQueue()
        self._lock = threading.Lock()
        self._executor: ProcessPoolExecutor | None = None
        self._warmed = False
        self.jobs: dict[str, Job] = {}
        self._reader = threading.Thread(
            target=self._read_progress, args=(self._queue,), name="twin-progress", daemon=True
        )
        self._reader.start()

    def _pool(self) -> ProcessPoolExecutor:
        with self._lock:
            if self._queue is None:
                raise RuntimeError("the twin pool is closed")
            if self._executor is None:
                self._executor = ProcessPoolExecutor(
                    max_workers=1,
                    mp_context=self._ctx,
                    initializer=_init,
                    initargs=(self._queue, self._nice),
                )
            return self._executor

    def warm_up(self) -> None:
        """Start the process and import the jobs' modules (once; the page asks for it when it
        lists profiles, before a twin is wanted), so a job does not wait for them."""
        with self._lock:
            if self._warmed:
                return
            self._warmed = True
        self._pool().submit(_run, "", _warm, ())

    def submit(
        self,
        kind: str,
        fn: Callable[..., Any],
        *args: Any,
        on_done: Callable[[Any], Any] | None = None,
    ) -> Job:
        """Run fn(*args, progress=...) in the twin process; on success on_done(result) runs in
        a server thread (to store it) and what it returns is the job's result."""
        job = Job(uuid.uuid4().hex[:12], kind, on_done=on_done)
        self._remember(job)
        try:
            future = self._pool().submit(_run, job.id, fn, args)
        except (BrokenProcessPool, RuntimeError):
            self._reset()
            future = self._pool().submit(_run, job.id, fn, args)
        future.add_done_callback(lambda f: self._finish(job, f))
        return job

    def _finish(self, job: Job, future: Future[Any]) -> None:
        """Publish the job's outcome: its result (through on_done first, which may store it
        and returns what the client sees), or why it failed. Nothing reads `done` before."""
        try:
            result = future.result()
        except BrokenProcessPool:
            self._reset()
            job.state, job.error = "failed", "the twin process died during the job"
        except Exception as exc:  # the job's own error: its message goes to the client
            job.state, job.error = "failed", f"{type(exc).__name__}: {exc}"
        else:
            try:
                job.result = result if job.on_done is None else job.on_done(result)
                job.state, job.progress = "done", 1.0
            except Exception as exc:
                log.exception("twin job %s: storing its result failed", job.id)
                job.state, job.error = "failed", f"storing the result failed: {exc}"
        job.done.set()

    def _reset(self) -> None:
        with self._lock:
            old, self._executor = self._executor, None
            self._warmed = False
        if old is not None:
            old.shutdown(wait=False, cancel_futures=True)

    def _remember(self, job: Job) -> None:
        with self._lock:
            self.jobs[job.id] = job
            if len(self.jobs) > KEEP_JOBS:
                finished = [j for j in self.jobs.values() if j.done.is_set()]
                for old in sorted(finished, key=lambda j: j.created_s)[
                    : len(self.jobs) - KEEP_JOBS
                ]:
                    del self.jobs[old.id]

    def _read_progress(self, queue: Any) -> None:
        while True:
            try:
                item = queue.get()
            except (EOFError, OSError):
                return
            if item is None:
                return
            job_id, fraction, text = item
            job = self.jobs.get(job_id)
            if job is not None and not job.done.is_set():
                job.state, job.progress, job.message = "running", fraction, text

    def close(self) -> None:
        """End the twin process (a job in flight is abandoned) and the progress reader, and
        free the semaphores of the pool and of the progress queue now (backend.process_pool):
        the server's process ends by a signal, which unlinks nothing."""
        with self._lock:
            old, self._executor = self._executor, None
            queue, self._queue = self._queue, None
        if old is not None:
            stop_pool(old)
        if queue is None:
            return
        with contextlib.suppress(OSError, ValueError):
            queue.put(None)
        self._reader.join(READER_JOIN_S)
        queue.close()
