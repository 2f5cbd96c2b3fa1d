"""The emergency stop as the server runs it: signal the worker's own channel, wait a bounded
time for its acknowledgement, kill it if none comes, and say exactly what happened.

Nothing here touches the database, the manager's lock or the command pipe, and nothing can make
it wait longer than ACK_TIMEOUT_S + KILL_WAIT_S: the channel is a shared-memory word and a non-
blocking pipe write; the wait is on the event loop (no thread needed, so a full thread pool
cannot delay it), woken by the worker's byte on the ack pipe: one wake-up, which matters on a
loaded machine where every wake-up of a polling loop can wait tens of milliseconds for a CPU.
The database is written afterwards, by the writer (best effort, journaled and retried), with
this result as the `estop` event."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from backend.runs.worker_handle import WorkerHandle

ACK_TIMEOUT_S = 0.5
KILL_WAIT_S = 0.3
POLL_S = 0.001
EXIT_CHECK_S = 0.05  # how often a wait looks whether the worker died meanwhile
WATCHDOG_NOTE = "the firmware watchdog vents within 250 ms of the last command"


@dataclass(frozen=True)
class EstopResult:
    """What the operator is told. vent_confirmed: the worker reported that rig.vent() returned
    (a measurement: False when no rig was open, outcome "no_rig", as nothing was vented);
    worker_killed: it did not confirm in time and was killed."""

    vent_confirmed: bool
    worker_killed: bool
    elapsed_ms: float
    run_id: int | None
    rig: str
    outcome: str  # vented, no_rig, vent_failed, killed, worker_dead, no_worker, worker_starting
    message: str

    def public(self) -> dict[str, Any]:
        body = asdict(self)
        body["aborted_run_id"] = self.run_id
        return body


class AckWatch:
    """Wakes the e-stops waiting on one worker when its ack pipe becomes readable. One reader
    per pipe on the event loop; any number of concurrent e-stops wait on it."""

    def __init__(self, handle: WorkerHandle, loop: asyncio.AbstractEventLoop) -> None:
        self.channel = handle.estop
        self.loop = loop
        self.waiters: list[tuple[int, asyncio.Future[None]]] = []
        loop.add_reader(self.channel.ack_recv.fileno(), self._readable)

    def _readable(self) -> None:
        self.channel.drain_acks()
        for seq, future in self.waiters:
            if self.channel.acknowledged(seq) and not future.done():
                future.set_result(None)
        self.waiters = [(s, f) for s, f in self.waiters if not f.done()]

    def close(self) -> None:
        self.loop.remove_reader(self.channel.ack_recv.fileno())

    async def wait(self, seq: int, deadline: float, handle: WorkerHandle) -> None:
        """Until seq is acknowledged, the worker is gone, or perf_counter() reaches deadline."""
        future = self.loop.create_future()
        self.waiters.append((seq, future))
        while not self.channel.acknowledged(seq) and not handle.exited.is_set():
            left = deadline - time.perf_counter()
            if left <= 0:
                return
            with contextlib.suppress(TimeoutError):
                # shield: a timeout here only ends this slice (to look at `exited`)
                await asyncio.wait_for(asyncio.shield(future), min(left, EXIT_CHECK_S))


_watches: dict[int, AckWatch] = {}


def ack_watch(handle: WorkerHandle) -> AckWatch:
    """The handle's AckWatch on the running loop (made once; dropped when the worker exits)."""
    key = id(handle)
    watch = _watches.get(key)
    if watch is None:
        watch = _watches[key] = AckWatch(handle, asyncio.get_running_loop())
        loop = watch.loop

        def drop_on_exit() -> None:
            loop.call_soon_threadsafe(_drop, key)

        handle.on_exited.append(drop_on_exit)
    return watch


def _drop(key: int) -> None:
    watch = _watches.pop(key, None)
    if watch is not None:
        watch.close()


def _exit_description(exitcode: int | None) -> str:
    if exitcode is None:
        return "exit status not known yet"
    if exitcode < 0:
        return f"killed by signal {-exitcode}"
    return f"exit code {exitcode}"


def _after_kill_note(rig: str) -> str:
    if rig == "serial":
        return f"; {WATCHDOG_NOTE}"
    return "; the simulated rig ended with the worker process"


async def signal_worker(
    handle: WorkerHandle | None,
    rig: str,
    run_id: int | None,
    before_kill: Callable[[str], None] | None = None,
) -> EstopResult:
    """Vent through the worker's e-stop channel; kill it when it does not confirm in time
    (before_kill(message) is told what will be said first, so the run's end can say it)."""
    t0 = time.perf_counter()

    def result(confirmed: bool, killed: bool, outcome: str, message: str) -> EstopResult:
        elapsed_ms = (time.perf_counter() - t0) * 1e3
        return EstopResult(confirmed, killed, round(elapsed_ms, 3), run_id, rig, outcome, message)

    if handle is None or not handle.alive():
        note = f"; {WATCHDOG_NOTE}" if rig == "serial" else ""
        return result(False, False, "no_worker", f"no worker process is running{note}")
    watch = ack_watch(handle)
    seq = handle.estop.trigger()
    if not handle.ready.is_set():  # still importing: no rig open yet; it handles the e-stop first
        text = "the worker is still starting and has no rig open; the e-stop waits for it"
        return result(False, False, "worker_starting", text)
    await watch.wait(seq, t0 + ACK_TIMEOUT_S, handle)
    if handle.estop.acknowledged(seq):
        outcome, _acked_run = handle.estop.ack_detail()
        ms = (time.perf_counter() - t0) * 1e3
        if outcome == "vented":
            return result(True, False, outcome, f"rig vented: the worker confirmed in {ms:.1f} ms")
        if outcome == "no_rig":
            text = f"no rig was open, nothing to vent (the worker answered in {ms:.1f} ms)"
            return result(False, False, outcome, text)
        text = "the worker could not vent the rig (see the server log)"
        if rig == "serial":
            text += f"; {WATCHDOG_NOTE}"
        return result(False, False, outcome, text)
    if handle.exited.is_set() or not handle.process.is_alive():
        # It died on its own (a crash, a kill -9) before it could answer: say so, not "killed".
        how = _exit_description(handle.process.exitcode)
        text = f"the worker had already exited ({how}) before it could vent"
        return result(False, False, "worker_dead", text + _after_kill_note(rig))
    why = f"the worker did not confirm within {ACK_TIMEOUT_S * 1e3:.0f} ms and was killed"
    if before_kill is not None:
        before_kill(why + _after_kill_note(rig))
    handle.kill()
    kill_deadline = time.perf_counter() + KILL_WAIT_S
    while handle.process.is_alive() and time.perf_counter() < kill_deadline:
        await asyncio.sleep(POLL_S)
    if handle.process.is_alive():
        why += " (it has not exited yet)"
    return result(False, True, "killed", why + _after_kill_note(rig))
