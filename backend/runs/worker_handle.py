"""The server's handle on the worker process: spawn it, send commands, watch it.

A reader thread waits on both the output pipe and the process sentinel, so a worker that dies
(killed, crashed) is noticed at once: everything it sent before dying is delivered first, then
`on_exit(exitcode)` is called.

Commands go through a sender thread and a small bounded outbox: `send` never writes to the pipe
itself, so a worker that stopped reading (SIGSTOP, a hang) can block only the sender thread;
the caller gets WorkerBusyError at once when the outbox is full, or after `timeout_s` when its
command was not taken, and a command that timed out is withdrawn (never sent late). The
emergency stop and the gains have channels of their own (backend.worker.channels).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import queue
import threading
from collections.abc import Callable, Iterator
from multiprocessing.connection import wait

from backend.worker.channels import EstopChannel, GainsMailbox
from backend.worker.messages import Command, Message, Shutdown, WorkerConfig
from backend.worker.process import worker_main

log = logging.getLogger(__name__)

SEND_TIMEOUT_S = 2.0
OUTBOX_SIZE = 8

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


class WorkerBusyError(RuntimeError):
    """The worker is not taking commands (hung or overloaded); the e-stop still works."""


class _Outgoing:
    def __init__(self, command: Command) -> None:
        self.command = command
        self.lock = threading.Lock()
        self.taken = False
        self.withdrawn = False
        self.done = threading.Event()
        self.error: Exception | None = None


class WorkerHandle:
    """One spawned worker. on_message(msg) and on_exit(exitcode, expected) run in its thread."""

    def __init__(
        self,
        config: WorkerConfig,
        on_message: Callable[[Message], None],
        on_exit: Callable[[int | None, bool], None],
    ) -> None:
        ctx = multiprocessing.get_context("spawn")
        cmd_recv, self._cmd_send = ctx.Pipe(duplex=False)
        self._out_recv, out_send = ctx.Pipe(duplex=False)
        self.estop = EstopChannel(ctx)
        self.gains = GainsMailbox(ctx)
        self.config = config
        args = (cmd_recv, out_send, config, self.estop.worker_end, self.gains)
        self.process = ctx.Process(target=worker_main, args=args, name="antrum-worker", daemon=True)
        with _single_threaded_math():
            self.process.start()
        cmd_recv.close()  # the child's ends: closing ours makes EOF visible when it dies
        out_send.close()
        self.estop.close_worker_end()
        self._on_message = on_message
        self._on_exit = on_exit
        self._outbox: queue.Queue[_Outgoing | None] = queue.Queue(maxsize=OUTBOX_SIZE)
        self.stopping = False
        self.exited = threading.Event()
        #: Set by the worker's first message: it is serving (before that it is still importing,
        #: and it opens no rig until its first run).
        self.ready = threading.Event()
        #: Called (in the reader thread) once the process has exited.
        self.on_exited: list[Callable[[], None]] = []
        self._reader = threading.Thread(target=self._read, name="worker-reader", daemon=True)
        self._reader.start()
        self._sender = threading.Thread(target=self._send_loop, name="worker-sender", daemon=True)
        self._sender.start()

    @property
    def pid(self) -> int | None:
        return self.process.pid

    def alive(self) -> bool:
        return not self.exited.is_set() and self.process.is_alive()

    def send(self, command: Command, timeout_s: float = SEND_TIMEOUT_S) -> None:
        """Hand a command to the sender thread and wait until it is in the pipe."""
        if self.exited.is_set():
            raise WorkerGoneError("the worker process is not running")
        item = _Outgoing(command)
        try:
            self._outbox.put_nowait(item)
        except queue.Full:
            raise WorkerBusyError(
                f"the worker is not taking commands ({OUTBOX_SIZE} are waiting); "
                "POST /api/estop still vents"
            ) from None
        if not item.done.wait(timeout_s):
            with item.lock:
                item.withdrawn = not item.taken
            raise WorkerBusyError(
                f"the worker did not take {type(command).__name__} within {timeout_s:g} s; "
                "POST /api/estop still vents"
            )
        if item.error is not None:
            raise WorkerGoneError(f"the worker process is not running: {item.error}")

    def _send_loop(self) -> None:
        while (item := self._outbox.get()) is not None:
            with item.lock:
                if item.withdrawn:
                    continue
                item.taken = True
            try:
                self._cmd_send.send(item.command)
            except (BrokenPipeError, OSError, ValueError) as exc:
                item.error = exc
            item.done.set()

    def _read(self) -> None:
        sentinel = self.process.sentinel
        while True:
            ready = wait([self._out_recv, sentinel])
            if self._out_recv in ready or self._out_recv.poll():
                try:
                    message = self._out_recv.recv()
                except (EOFError, OSError):
                    break
                self.ready.set()
                try:
                    self._on_message(message)
                except Exception:  # one bad message must not stop the watcher
                    log.exception("handling a worker message failed")
                continue
            break  # the process ended and its pipe is drained
        self.process.join(5.0)
        self.exited.set()
        for callback in self.on_exited:
            try:
                callback()
            except Exception:
                log.exception("an exit callback failed")
        self._fail_outbox()
        self._on_exit(self.process.exitcode, self.stopping)

    def _fail_outbox(self) -> None:
        # A sender blocked on the dead worker's pipe gets EPIPE; this ends its loop after.
        with contextlib.suppress(queue.Full):
            self._outbox.put_nowait(None)

    def kill(self) -> None:
        """SIGKILL the worker (it did not confirm an e-stop); the reader reports its exit."""
        with contextlib.suppress(ProcessLookupError, OSError, AttributeError):
            self.process.kill()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Ask the worker to vent and exit; terminate it if it does not."""
        self.stopping = True
        with contextlib.suppress(WorkerGoneError, WorkerBusyError):
            self.send(Shutdown(), timeout_s=1.0)
        self.process.join(timeout_s)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout_s)
        self._reader.join(timeout_s)
