"""The server's handle on the worker process: spawn it, send commands, watch it.

A reader thread waits on both the output pipe and the process sentinel, so a worker that dies
(killed, crashed) is noticed at once: everything it sent before dying is delivered first, then
`on_exit(exitcode)` is called.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import threading
from collections.abc import Callable, Iterator
from multiprocessing.connection import wait
from typing import Any

from backend.worker.messages import WorkerConfig
from backend.worker.process import worker_main

log = logging.getLogger(__name__)


#: BLAS/OpenMP thread pools are created when the child imports numpy, before it can raise its
#: own priority, so they would stay at normal priority and stall the real-time loop whenever the
#: loop waits for them (measured: 50-130 ms stalls under load). The loop's matrices are 2x2 to
#: 5x5: one thread is also the fastest.
_MATH_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _single_threaded_math() -> Iterator[None]:
    """The child inherits the environment at spawn: set one math thread for it, then restore."""
    saved = {name: os.environ.get(name) for name in _MATH_THREADS}
    os.environ.update({name: "1" for name in _MATH_THREADS})
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


class WorkerGoneError(RuntimeError):
    """The worker process is not running (it died or is restarting); retry shortly."""


class WorkerHandle:
    """One spawned worker. on_message(msg) and on_exit(exitcode, expected) run in its thread."""

    def __init__(
        self,
        config: WorkerConfig,
        on_message: Callable[[tuple[Any, ...]], None],
        on_exit: Callable[[int | None, bool], None],
    ) -> None:
        ctx = multiprocessing.get_context("spawn")
        cmd_recv, self._cmd_send = ctx.Pipe(duplex=False)
        self._out_recv, out_send = ctx.Pipe(duplex=False)
        self.process = ctx.Process(
            target=worker_main, args=(cmd_recv, out_send, config), name="antrum-worker", daemon=True
        )
        with _single_threaded_math():
            self.process.start()
        cmd_recv.close()  # the child's ends: closing ours makes EOF visible when it dies
        out_send.close()
        self._on_message = on_message
        self._on_exit = on_exit
        self._lock = threading.Lock()
        self.stopping = False
        self._reader = threading.Thread(target=self._read, name="worker-reader", daemon=True)
        self._reader.start()

    @property
    def pid(self) -> int | None:
        return self.process.pid

    def alive(self) -> bool:
        return self.process.is_alive()

    def send(self, command: dict[str, Any]) -> None:
        with self._lock:
            try:
                self._cmd_send.send(command)
            except (BrokenPipeError, OSError) as exc:
                raise WorkerGoneError(f"the worker process is not running: {exc}") from exc

    def _read(self) -> None:
        sentinel = self.process.sentinel
        while True:
            ready = wait([self._out_recv, sentinel])
            if self._out_recv in ready or self._out_recv.poll():
                try:
                    message = self._out_recv.recv()
                except (EOFError, OSError):
                    break
                try:
                    self._on_message(message)
                except Exception:  # one bad message must not stop the watcher
                    log.exception("handling a worker message failed")
                continue
            break  # the process ended and its pipe is drained
        self.process.join(5.0)
        self._on_exit(self.process.exitcode, self.stopping)

    def stop(self, timeout_s: float = 5.0) -> None:
        """Ask the worker to vent and exit; terminate it if it does not."""
        self.stopping = True
        with contextlib.suppress(WorkerGoneError):
            self.send({"cmd": "shutdown"})
        self.process.join(timeout_s)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout_s)
        self._reader.join(timeout_s)
