"""The run manager: one live run at a time, its life cycle, and the worker's output.

Handlers call `start_run`, `stop_run`, `set_gains`, `set_mode`, `estop`. The manager's lock
only guards the live slot: no send to the worker and no database write happens under it, and
the e-stop does not take it at all (backend.runs.estop). Commands time out
(WorkerBusyError); gains go to the worker's one-slot mailbox (latest wins).

The worker's messages arrive in the worker handle's reader thread and go to the single writer
(samples, then in order every event, run update and the run's end with its metrics), to the
stream hub and to the 3D view. The live slot is freed when the writer has handled the run's
end (stored, or journaled while the database refuses writes), so a run that reads `completed`
already has its metrics.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sqlalchemy import Engine
from sqlmodel import Session

from backend.db import crud
from backend.db.models import Run, utc_now
from backend.runconfig.model import RunConfig
from backend.runconfig.timeline import TimelineChange, TimelineEnd
from backend.runs import estop as estop_service
from backend.runs.admission import software_version
from backend.runs.live_output import View, end_view, reset_view
from backend.runs.live_run import LiveRun
from backend.runs.run_end import store_end
from backend.runs.stream_hub import StreamHub
from backend.runs.worker_handle import WorkerBusyError, WorkerGoneError, WorkerHandle
from backend.runs.worker_output import WorkerOutput
from backend.storage.journal import Journal
from backend.storage.write_ops import EndOp, EventOp
from backend.storage.writer import SampleWriter
from backend.worker.messages import (
    AbortRun,
    Command,
    ContinueHold,
    PauseRun,
    RunSpec,
    SetGains,
    SetMode,
    StartRun,
    StopRun,
    WorkerConfig,
)

#: A live run's worker silent this long (three of its 0.5 s status periods) is shown `stalled`.
STALLED_AFTER_S = 1.5

log = logging.getLogger(__name__)

INTERRUPTED = "the server stopped while the run was live; samples committed before that are kept"


class RunConflictError(RuntimeError):
    """409: a run is live (start), or the run addressed is not the live one (change)."""


class RunManager:
    def __init__(
        self,
        *,
        engine: Engine,
        writer_engine: Engine,
        journal_path: Path | None,
        worker_config: WorkerConfig,
        hub: StreamHub,
        stream_hz: float,
        batch_steps: int,
        view: View | None = None,
    ) -> None:
        self.engine = engine
        self.worker_config = worker_config
        self.hub = hub
        self.batch_steps = batch_steps
        self.view = view
        journal = None if journal_path is None else Journal(journal_path)
        self.writer = SampleWriter(
            writer_engine, journal, end_run=store_end, on_lost=self._storage_lost
        )
        self.live: LiveRun | None = None
        self.loop_status: dict[str, Any] = {"state": "starting"}
        self.loop_status_s = time.monotonic()  # when the worker last sent it
        # the live slot, the loop status and the run's end are this manager's (its LiveSlot)
        self.output = WorkerOutput(
            writer=self.writer, hub=hub, view=view, slot=self, stream_dt_s=1.0 / stream_hz
        )
        self.restarts = 0
        #: Called at the start of every e-stop, before the vent is signalled: each must only set
        #: a flag (the queue's halt), never wait.
        self.estop_listeners: list[Callable[[], None]] = []
        self._lock = threading.Lock()
        self._starting = False
        self._closing = False
        self.worker: WorkerHandle | None = None

    # -- life cycle -----------------------------------------------------------------------

    def start(self) -> list[int]:
        """Replay a journal left behind, end runs a previous server left live as interrupted
        (with their metrics, from their stored samples), then spawn the worker."""
        self.writer.replay_now()
        with Session(self.engine) as session:
            ids = crud.live_run_ids(session)
        for run_id in ids:
            self.writer.put(EndOp(run_id, "interrupted", INTERRUPTED))
        self.writer.flush()
        self._spawn()
        return ids

    def close(self) -> None:
        self._closing = True
        if self.worker is not None:
            self.worker.stop()
        self.writer.flush()
        self.writer.close()

    def _spawn(self) -> None:
        self.worker = WorkerHandle(self.worker_config, self.output.on_message, self._on_exit)

    # -- operations (request handlers) ----------------------------------------------------

    def start_run(
        self,
        *,
        meta: dict[str, Any],
        config: RunConfig,
        check: dict[str, Any] | None = None,
        source_run_id: int | None = None,
        timeline: tuple[TimelineChange, ...] = (),
        ending: TimelineEnd | None = None,
        stop_at_step: int | None = None,
    ) -> Run:
        """Create the run row (its RunConfig stored as JSON, a replay linked to its source) and
        start it in the worker; RunConflictError if one is live. check: the pre-run check's
        report, stored as the run's `check` event; timeline: live changes to apply at their
        control steps, ending: how it ends after its last step (a replay's, as its source)."""
        with self._lock:
            self._check_free()
            self._starting = True
        try:
            row = Run(
                **meta,
                status="pending",
                config=config.to_dict(),
                software_version=software_version(),
                source_run_id=source_run_id,
            )
            with Session(self.engine) as session:
                run = crud.create_run(session, run=row)
                session.expunge(run)
            assert run.id is not None
            live = LiveRun(
                run.id, config.rate_hz, protocol=config.protocol is not None, done=threading.Event()
            )
            with self._lock:
                self.live = live
        finally:
            self._starting = False
        if check is not None:
            verdict = "stable" if check.get("stable") else "unstable"
            message = f"pre-run check: the sampled loop is {verdict}"
            self.writer.put(
                EventOp(t_s=0.0, kind="check", message=message, run_id=run.id, data=check)
            )
        spec = RunSpec(
            run.id,
            config,
            batch_steps=self.batch_steps,
            timeline=timeline,
            ending=ending,
            supervised=source_run_id is None,  # a replay applies its source's suspensions
            stop_at_step=stop_at_step,
        )
        if self.view is not None:
            reset_view(self.view, meta["object"], config)
        handle = self.worker
        try:
            if handle is None:
                raise WorkerGoneError("the worker has not started")
            handle.send(StartRun(spec, estop_seq=handle.estop.last_seq))
        except (WorkerGoneError, WorkerBusyError) as exc:
            self._abandon(live, f"could not start: {exc}")
            raise
        return run

    def _check_free(self) -> None:
        if self.live is not None:
            raise RunConflictError(
                f"run {self.live.run_id} is live: stop it (POST /api/runs/"
                f"{self.live.run_id}/stop) before starting another"
            )
        if self._starting:
            raise RunConflictError("another run is being started")

    def _abandon(self, live: LiveRun, reason: str) -> None:
        live.ended = True
        self.writer.put(EndOp(live.run_id, "failed", reason, 0))
        self.writer.call(lambda: self._free(live.run_id))

    def live_run(self, run_id: int) -> LiveRun:
        live = self.live
        if live is None or live.run_id != run_id or live.ended:
            raise RunConflictError(f"run {run_id} is not live; only the live run can be changed")
        return live

    def stop_run(self, run_id: int, operator: str = "") -> None:
        self.live_run(run_id)
        reason = f"stopped by {operator}" if operator else "stopped by the operator"
        self._send(StopRun(run_id, reason, time.monotonic(), operator))

    def set_gains(self, command: SetGains) -> LiveRun:
        live = self.live_run(command.run_id)
        handle = self.worker
        if handle is None or not handle.alive():
            raise WorkerGoneError("the worker process is not running")
        handle.gains.post(command)
        return live

    def set_mode(
        self, run_id: int, *, mode: str, trajectory: dict[str, Any], admittance_enabled: bool
    ) -> None:
        live = self.live_run(run_id)
        if live.protocol:
            raise RunConflictError(
                f"run {run_id} plays a protocol: its steps switch the wave; stop it to run "
                "another mode"
            )
        self._send(SetMode(run_id, mode, trajectory, admittance_enabled))

    def pause_run(self, run_id: int, operator: str = "", *, resume: bool = False) -> None:
        """Pause the live run (a suspension relaxed under control) or resume a paused one;
        the worker says what it did in an event (an error event when there was nothing to)."""
        self.live_run(run_id)
        self._send(PauseRun(run_id, operator, resume))

    def continue_hold(self, run_id: int, operator: str = "") -> dict[str, Any]:
        """Continue the hold the live protocol run waits in, as the worker last said it does
        (RunConflictError otherwise); the worker enters the next step and stores who."""
        self.live_run(run_id)
        step = (
            self.loop_status.get("protocol") if self.loop_status.get("run_id") == run_id else None
        )
        if not step or not step.get("waiting"):
            raise RunConflictError(f"run {run_id} is not waiting for an operator to continue")
        self._send(ContinueHold(run_id, operator))
        return step

    async def estop(self) -> estop_service.EstopResult:
        """Vent now (backend.runs.estop). A worker that confirms ends the run `aborted`
        itself and says why; one that is killed leaves the run `aborted` with what the server
        did. The `estop` event is stored by the writer once the database takes it."""
        live = self.live
        run_id = None if live is None else live.run_id
        for listener in self.estop_listeners:
            listener()

        def before_kill(message: str) -> None:
            if live is not None:
                live.override = ("aborted", f"emergency stop: {message}")

        result = await estop_service.signal_worker(
            self.worker, self.worker_config.rig, run_id, before_kill
        )
        # the run time of the last step before the vent (0 before the first), as other events
        # carry theirs; None only when no run was live
        t_s = None if live is None else live.run_time_s
        text = f"emergency stop: {result.message}"
        stored = EventOp(t_s=t_s, kind="estop", message=text, run_id=run_id, data=result.public())
        self.writer.put(stored)
        self.output.publish_event(
            t_s=t_s, kind="estop", message=result.message, run_id=run_id, data=result.public()
        )
        return result

    def _send(self, command: Command) -> None:
        handle = self.worker
        if handle is None:
            raise WorkerGoneError("the worker has not started")
        handle.send(command)

    def status(self) -> dict[str, Any]:
        worker = self.worker
        return {
            "worker_alive": worker is not None and worker.alive(),
            "worker_pid": None if worker is None else worker.pid,
            "worker_restarts": self.restarts,
            "live_run_id": None if self.live is None else self.live.run_id,
            "loop": self.loop_now(),
            "writer": self.writer.stats(),
        }

    def loop_now(self) -> dict[str, Any]:
        """The worker's last status, or `stalled` (with for how long) when a live run's worker
        has sent none for STALLED_AFTER_S: it sends one every status period while it steps, so
        silence means the loop stands still (stopped, starved), which its `stall` event then
        records with the missed steps when it resumes."""
        loop = dict(self.loop_status)
        quiet_s = time.monotonic() - self.loop_status_s
        if loop.get("state") == "running" and self.live is not None and quiet_s > STALLED_AFTER_S:
            loop["state"] = "stalled"
            loop["stalled_for_s"] = round(quiet_s, 1)
        return loop

    def status_received(self, status: dict[str, Any]) -> None:
        """The worker's status (in the reader thread): kept with when it came, for loop_now."""
        self.loop_status = status
        self.loop_status_s = time.monotonic()

    # -- ends -----------------------------------------------------------------------------

    def end_live(
        self, run_id: int, status: str, reason: str, steps: int | None, *, died: bool = False
    ) -> None:
        """The run ended: the worker's Ended (it knows why, so its word stands), or its death
        (then what the server decided, an e-stop kill or a storage abort, if anything)."""
        live = self.live
        if live is not None and live.run_id == run_id:
            live.ended = True
            if died and live.override is not None:
                status, reason = live.override
        self.writer.put(EndOp(run_id, status, reason, steps, utc_now()))
        self.writer.call(lambda: self._free(run_id))
        self.output.publish_run(run_id, status, reason, steps)
        if self.view is not None and (live is None or live.run_id == run_id):
            end_view(self.view)  # the live rig only: idle, vented, at rest

    def _free(self, run_id: int) -> None:
        with self._lock:
            live = self.live
            if live is not None and live.run_id == run_id:
                self.live = None
                if live.done is not None:
                    live.done.set()

    def _on_exit(self, exitcode: int | None, expected: bool) -> None:
        if expected or self._closing:
            return
        reason = f"worker process died (exit code {exitcode})"
        log.error(reason)
        live = self.live
        if live is not None and not live.ended:
            data = {"exitcode": exitcode}
            self.output.on_event(
                t_s=None, kind="fault", message=reason, run_id=live.run_id, data=data
            )
            self.end_live(live.run_id, "failed", reason, None, died=True)
        self.restarts += 1
        self._spawn()

    def _storage_lost(self, run_id: int, reason: str) -> None:
        """In the writer thread: samples of run_id can be kept nowhere. Vent and abort it."""
        live = self.live
        if live is None or live.run_id != run_id:
            return
        live.override = ("aborted", f"aborted: {reason}")
        threading.Thread(target=self._abort, args=(run_id, reason), daemon=True).start()

    def _abort(self, run_id: int, reason: str) -> None:
        handle = self.worker
        try:
            self._send(AbortRun(run_id, f"aborted: {reason}", "fault"))
        except (WorkerGoneError, WorkerBusyError):
            if handle is not None:  # the pipe is not taking it: vent through the e-stop path
                handle.estop.trigger()
