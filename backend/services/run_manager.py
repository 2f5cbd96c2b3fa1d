"""The run manager: one live run at a time, its life cycle, and the worker's output.

Handlers call `start_run`, `stop_run`, `set_gains`, `set_mode`, `estop`; the worker's messages
arrive in the worker handle's reader thread and go to the single sample writer (samples, and in
order after them every event and the final status with its metrics), to the stream hub and to
the 3D view. The live slot is cleared only after the final status is committed, so a run that
reads `completed` already has its metrics.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Engine
from sqlmodel import Session

from backend.db import crud
from backend.db.models import Run, utc_now
from backend.db.sample_writer import SampleWriter
from backend.services import metrics as run_metrics
from backend.services.live_output import View, decimate, push_view, reset_view, samples_message
from backend.services.run_config import ResolvedRun, software_version
from backend.services.stream_hub import StreamHub
from backend.services.worker_handle import WorkerGoneError, WorkerHandle
from backend.worker.messages import RunSpec, WorkerConfig

log = logging.getLogger(__name__)

ESTOP_WAIT_S = 1.0


class RunConflictError(RuntimeError):
    """409: a run is live (start), or the run addressed is not the live one (change)."""


@dataclass
class LiveRun:
    run_id: int
    rate_hz: float
    steps_received: int = 0
    next_stream_t_s: float = 0.0
    override: tuple[str, str] | None = None  # (status, reason) the server decided (e-stop)
    ended: bool = False
    done: threading.Event | None = None


class RunManager:
    def __init__(
        self,
        *,
        engine: Engine,
        worker_config: WorkerConfig,
        hub: StreamHub,
        stream_hz: float,
        batch_steps: int,
        view: View | None = None,
    ) -> None:
        self.engine = engine
        self.worker_config = worker_config
        self.hub = hub
        self.stream_dt_s = 1.0 / stream_hz
        self.batch_steps = batch_steps
        self.view = view
        self.writer = SampleWriter(engine)
        self.live: LiveRun | None = None
        self.loop_status: dict[str, Any] = {"state": "starting"}
        self.restarts = 0
        self._lock = threading.RLock()
        self._closing = False
        self.worker: WorkerHandle | None = None

    # -- life cycle -----------------------------------------------------------------------

    def start(self) -> list[int]:
        """Mark runs a previous server left live as interrupted, then spawn the worker."""
        with Session(self.engine) as session:
            ids = crud.interrupt_live_runs(
                session,
                reason="the server stopped while the run was live; samples committed "
                "before that are kept",
            )
        self._spawn()
        return ids

    def close(self) -> None:
        self._closing = True
        if self.worker is not None:
            self.worker.stop()
        self.writer.flush()
        self.writer.close()

    def _spawn(self) -> None:
        self.worker = WorkerHandle(self.worker_config, self._on_message, self._on_exit)

    # -- operations (request handlers) ----------------------------------------------------

    def start_run(self, *, meta: dict[str, Any], resolved: ResolvedRun) -> Run:
        """Create the run row and start it in the worker; RunConflictError if one is live."""
        with self._lock:
            if self.live is not None:
                raise RunConflictError(
                    f"run {self.live.run_id} is live: stop it (POST /api/runs/"
                    f"{self.live.run_id}/stop) before starting another"
                )
            row = Run(
                **meta,
                status="pending",
                config=resolved.config,
                software_version=software_version(),
            )
            with Session(self.engine) as session:
                run = crud.create_run(session, run=row)
            assert run.id is not None
            self.live = LiveRun(run.id, resolved.settings.rate_hz, done=threading.Event())
            spec = RunSpec(
                run.id,
                resolved.settings,
                resolved.object_spec,
                seed=resolved.seed,
                realtime=resolved.realtime,
                batch_steps=self.batch_steps,
            )
            if self.view is not None:
                reset_view(self.view, meta["object"], resolved.object_spec)
            try:
                self._send({"cmd": "start", "spec": spec})
            except WorkerGoneError as exc:
                self.live = None
                with Session(self.engine) as session:
                    crud.update_run(
                        session, run_id=run.id, status="failed", reason=str(exc), ended_at=utc_now()
                    )
                raise
            return run

    def live_run(self, run_id: int) -> LiveRun:
        live = self.live
        if live is None or live.run_id != run_id or live.ended:
            raise RunConflictError(f"run {run_id} is not live; only the live run can be changed")
        return live

    def stop_run(self, run_id: int) -> None:
        with self._lock:
            self.live_run(run_id)
            self._send({"cmd": "stop"})

    def set_gains(
        self, run_id: int, *, gains: dict[str, float], ramp_s: float | None, enabled: bool | None
    ) -> LiveRun:
        with self._lock:
            live = self.live_run(run_id)
            self._send({"cmd": "set_gains", "gains": gains, "ramp_s": ramp_s, "enabled": enabled})
            return live

    def set_mode(
        self, run_id: int, *, mode: str, trajectory: dict[str, Any], admittance_enabled: bool
    ) -> None:
        with self._lock:
            self.live_run(run_id)
            self._send(
                {
                    "cmd": "set_mode",
                    "mode": mode,
                    "trajectory": trajectory,
                    "admittance_enabled": admittance_enabled,
                }
            )

    def estop(self) -> int | None:
        """Vent now. The live run (if any) is marked aborted at once, whatever the worker does;
        a worker that does not end the run within ESTOP_WAIT_S is killed."""
        with self._lock:
            live = self.live
            reason = "emergency stop: the rig was vented by the operator"
            if live is not None:
                live.override = ("aborted", reason)
                with Session(self.engine) as session:
                    crud.update_run(session, run_id=live.run_id, status="aborted", reason=reason)
            with contextlib.suppress(WorkerGoneError):
                self._send({"cmd": "estop"})
        if live is not None and live.done is not None and not live.done.wait(ESTOP_WAIT_S):
            log.error("worker did not end run %s after an e-stop: killing it", live.run_id)
            if self.worker is not None:
                self.worker.process.kill()
        return None if live is None else live.run_id

    def _send(self, command: dict[str, Any]) -> None:
        if self.worker is None:
            raise WorkerGoneError("the worker has not started")
        self.worker.send(command)

    def status(self) -> dict[str, Any]:
        worker = self.worker
        return {
            "worker_alive": worker is not None and worker.alive(),
            "worker_pid": None if worker is None else worker.pid,
            "worker_restarts": self.restarts,
            "live_run_id": None if self.live is None else self.live.run_id,
            "loop": dict(self.loop_status),
            "writer": {"rows_written": self.writer.rows_written, "errors": self.writer.errors},
        }

    # -- worker output (reader thread) ----------------------------------------------------

    def _on_message(self, message: tuple[Any, ...]) -> None:
        kind = message[0]
        if kind == "samples":
            self._on_samples(*message[1:])
        elif kind == "event":
            self._on_event(*message[1:])
        elif kind == "started":
            self._on_started(message[1], message[2])
        elif kind == "ended":
            self._on_ended(message[1], message[2], message[3])
        elif kind == "status":
            self.loop_status = message[1]
            self.hub.publish({"type": "status", **message[1]})

    def _on_samples(self, run_id: int, start: int, batch: NDArray[np.float64], sent: float) -> None:
        self.writer.put(run_id, start, batch)
        live = self.live
        if live is not None and live.run_id == run_id:
            live.steps_received = start + batch.shape[0]
            keep, live.next_stream_t_s = decimate(
                batch[:, 0], live.next_stream_t_s, self.stream_dt_s
            )
            if keep and self.hub.n_clients:
                self.hub.publish(samples_message(run_id, start, batch, keep, sent))
        if self.view is not None:
            push_view(self.view, batch)

    def _on_event(
        self,
        run_id: int | None,
        t_s: float | None,
        kind: str,
        message: str,
        data: dict[str, Any] | None,
    ) -> None:
        def store() -> None:
            with Session(self.engine) as session:
                crud.add_event(
                    session, run_id=run_id, kind=kind, message=message, t_s=t_s, data=data
                )

        self.writer.call(store)
        self.hub.publish(
            {
                "type": "event",
                "run_id": run_id,
                "t_s": t_s,
                "kind": kind,
                "message": message,
                "data": data,
            }
        )

    def _on_started(self, run_id: int, rig: dict[str, Any]) -> None:
        def store() -> None:
            with Session(self.engine) as session:
                crud.update_run(session, run_id=run_id, status="running", started_at=utc_now())

        self.writer.call(store)

    def _on_ended(self, run_id: int, status: str, reason: str) -> None:
        live = self.live
        if live is not None and live.run_id == run_id:
            live.ended = True
            if live.override is not None:
                status, reason = live.override
        self.writer.call(lambda: self._finalize(run_id, status, reason))

    def _on_exit(self, exitcode: int | None, expected: bool) -> None:
        if expected or self._closing:
            return
        reason = f"worker process died (exit code {exitcode})"
        log.error(reason)
        live = self.live
        if live is not None and not live.ended:
            live.ended = True
            status, why = live.override or ("failed", reason)
            self._on_event(live.run_id, None, "fault", reason, {"exitcode": exitcode})
            self.writer.call(lambda: self._finalize(live.run_id, status, why))
        self.restarts += 1
        self._spawn()

    def _finalize(self, run_id: int, status: str, reason: str) -> None:
        """In the writer thread, after every sample of the run: status, metrics, sample count.
        The live slot is freed even if this fails, so one bad run cannot block the next."""
        try:
            n_steps = self._store_end(run_id, status, reason)
        finally:
            with self._lock:
                live = self.live
                if live is not None and live.run_id == run_id:
                    self.live = None
                    if live.done is not None:
                        live.done.set()
        self.hub.publish(
            {
                "type": "run",
                "run_id": run_id,
                "status": status,
                "reason": reason,
                "n_samples": n_steps,
            }
        )

    def _store_end(self, run_id: int, status: str, reason: str) -> int:
        with Session(self.engine) as session:
            run = crud.get_run(session, run_id=run_id)
            config = None if run is None else run.config
            conn = session.connection()
            n_steps = crud.count_samples(conn, run_id=run_id) // 5
            metrics = run_metrics.final_metrics(conn, run_id=run_id, config=config)
            crud.update_run(
                session,
                run_id=run_id,
                status=status,
                reason=reason,
                ended_at=utc_now(),
                n_samples=n_steps,
                metrics=metrics,
            )
        return n_steps
