"""The worker process: receives commands, runs one closed loop at a time, sends batches out.

Request handlers never touch the rig: this process owns it. Between runs it blocks on the command
pipe (an emergency stop vents at once); during a run it checks the pipe before every step and,
in real-time mode, while it waits for the next deadline, so a stop or an emergency stop acts
within one period at most (immediately while waiting).
"""

from __future__ import annotations

import time
from dataclasses import asdict
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from backend.worker.messages import BATCH_COLUMNS, RunSpec, WorkerConfig, pack_row
from backend.worker.pacing import DeadlinePacer
from backend.worker.rigs import make_serial_rig, make_sim_rig
from backend.worker.scheduling import raise_priority, set_scheduler
from controller.admittance import AdmittanceGains
from controller.trajectory import Trajectory
from hardware.closed_loop import ClosedLoop
from hardware.errors import RigError, SafetyLimitError
from hardware.rig import Rig


class _Live:
    """The run in progress: its loop, rig, pacer and the batch being filled."""

    def __init__(self, spec: RunSpec, rig: Rig) -> None:
        self.spec = spec
        self.rig = rig
        self.loop = ClosedLoop(rig, spec.settings)
        self.pacer = DeadlinePacer(spec.settings.dt_s) if spec.realtime else None
        self.batch = np.empty((spec.batch_steps, BATCH_COLUMNS))
        self.n_batch = 0
        self.batch_start = 0
        self.last_flush_s = time.perf_counter()
        self.started_s = time.perf_counter()


class Worker:
    """One worker: `serve()` until a shutdown command or the server's end of the pipe closes."""

    def __init__(self, commands: Connection, out: Connection, config: WorkerConfig) -> None:
        self.commands = commands
        self.out = out
        self.config = config
        self.live: _Live | None = None
        self.serial_rig: Rig | None = None
        self.running = True
        self.last_status_s = 0.0
        self.last_run: dict[str, Any] | None = None
        self.scheduler = ""

    def serve(self) -> None:
        self.send_status()
        while self.running:
            if self.live is None:
                self.poll(self.config.status_period_s)
            else:
                self.step()
            if time.perf_counter() - self.last_status_s > self.config.status_period_s:
                self.send_status()
        self._close_rigs()

    # -- commands -------------------------------------------------------------------------

    def poll(self, timeout_s: float) -> None:
        """Service every pending command, waiting at most timeout_s for the first."""
        try:
            while self.running and self.commands.poll(timeout_s):
                self.handle(self.commands.recv())
                timeout_s = 0.0
        except (EOFError, OSError):
            # The server is gone (its end of the pipe closed): vent and leave.
            if self.live is not None:
                self.live.rig.vent()
            self.running = False

    def handle(self, command: dict[str, Any]) -> None:
        kind = command["cmd"]
        if kind == "estop":
            self.estop()
        elif kind == "shutdown":
            self.running = False
            if self.live is not None:
                self.end("interrupted", "the server shut down during the run")
        elif kind == "start":
            self.start(command["spec"])
        elif self.live is None:
            self.event(None, "error", f"command {kind!r} ignored: no run is live")
        elif kind == "stop":
            self.end("stopped", "stopped by the operator")
        elif kind == "set_gains":
            self.set_gains(command)
        elif kind == "set_mode":
            self.set_mode(command)
        else:
            self.event(self.live.spec.run_id, "error", f"unknown command {kind!r}")

    def start(self, spec: RunSpec) -> None:
        if self.live is not None:
            self.send("ended", spec.run_id, "failed", "a run is already live in the worker", 0)
            return
        try:
            rig = self._rig_for(spec)
            self.live = _Live(spec, rig)
        except (RigError, ValueError, OSError) as exc:
            self.send("ended", spec.run_id, "failed", f"could not start the rig: {exc}", 0)
            return
        if spec.realtime:
            self.scheduler = set_scheduler(self.config.rt_priority)
        info = asdict(rig.info)
        self.send("started", spec.run_id, info)
        self.event(spec.run_id, "start", f"run started on the {info['kind']} rig", 0.0)

    def estop(self) -> None:
        """Vent now, whatever the state; a live run ends `aborted`."""
        rig = self.live.rig if self.live is not None else self.serial_rig
        if rig is not None:
            rig.vent()
        if self.live is not None:
            self.end("aborted", "emergency stop: the rig was vented by the operator", "estop")
        else:
            self.event(None, "estop", "emergency stop while idle: the rig was vented")

    def set_gains(self, command: dict[str, Any]) -> None:
        live = self.live
        assert live is not None
        t_s = live.loop.t_s
        try:
            gains = AdmittanceGains(**command["gains"])
            live.loop.set_gains(gains, command.get("ramp_s"))
        except ValueError as exc:
            self.event(live.spec.run_id, "error", f"gains refused: {exc}", t_s)
            return
        if command.get("enabled") is not None:
            live.loop.set_admittance_enabled(bool(command["enabled"]))
        data = {**command["gains"], "ramp_s": command.get("ramp_s")}
        data["enabled"] = live.loop.admittance_enabled
        self.event(live.spec.run_id, "gains", "admittance gains changed (ramped)", t_s, data)

    def set_mode(self, command: dict[str, Any]) -> None:
        live = self.live
        assert live is not None
        t_s = live.loop.t_s
        trajectory = Trajectory.from_dict(command["trajectory"])
        live.loop.set_trajectory(trajectory)
        live.loop.set_admittance_enabled(bool(command["admittance_enabled"]))
        data = {
            "mode": command["mode"],
            "trajectory": command["trajectory"],
            "admittance_enabled": live.loop.admittance_enabled,
            # The new wave's clock reads zero at this run time (it continues without a jump).
            "trajectory_origin_s": live.loop.trajectory_origin_s,
        }
        self.event(live.spec.run_id, "mode", f"mode changed to {command['mode']}", t_s, data)

    # -- the loop -------------------------------------------------------------------------

    def step(self) -> None:
        live = self.live
        assert live is not None
        self.poll(0.0)
        if self.live is not live:
            return
        try:
            sample = live.loop.step()
        except SafetyLimitError as exc:
            self.end("aborted", str(exc), "safety")
            return
        except (RigError, ValueError, ArithmeticError) as exc:
            live.rig.vent()
            self.end("failed", f"{type(exc).__name__}: {exc}", "fault")
            return
        pack_row(live.batch[live.n_batch], sample)
        live.n_batch += 1
        if live.loop.done:
            self.end("completed", "")
            return
        now = time.perf_counter()
        if live.n_batch == live.batch.shape[0] or (
            live.pacer is not None and now - live.last_flush_s > live.spec.flush_s
        ):
            self.flush()
        if live.pacer is not None:
            live.pacer.wait(self.poll)

    def flush(self) -> None:
        live = self.live
        assert live is not None
        if live.n_batch:
            batch = live.batch[: live.n_batch].copy()
            self.send("samples", live.spec.run_id, live.batch_start, batch, time.time())
            live.batch_start += live.n_batch
            live.n_batch = 0
        live.last_flush_s = time.perf_counter()

    def end(self, status: str, reason: str, event_kind: str | None = None) -> None:
        live = self.live
        assert live is not None
        self.flush()
        live.rig.vent()
        if live.rig is not self.serial_rig:
            live.rig.close()
        run_id, t_s = live.spec.run_id, live.loop.t_s
        if event_kind is not None:
            self.event(run_id, event_kind, reason, t_s)
        self.last_run = {"run_id": run_id, "status": status, "scheduler": self.scheduler}
        self.last_run.update(self._loop_stats(live))
        if live.spec.realtime:
            self.scheduler = set_scheduler(0)
        self.live = None
        self.send_status()
        self.send("ended", run_id, status, reason, live.loop.steps_done)

    # -- plumbing -------------------------------------------------------------------------

    def _rig_for(self, spec: RunSpec) -> Rig:
        if self.config.rig == "sim":
            return make_sim_rig(spec.object_spec, spec.seed)
        if self.serial_rig is None:
            if not self.config.serial_port:
                raise ValueError("serial_port: the serial rig needs a port")
            self.serial_rig = make_serial_rig(
                self.config.serial_port,
                force_limit_n=self.config.force_limit_n,
                pressure_min_pa=self.config.pressure_min_pa,
                pressure_max_pa=self.config.pressure_max_pa,
            )
        return self.serial_rig

    def event(
        self,
        run_id: int | None,
        kind: str,
        message: str,
        t_s: float | None = None,
        data: dict[str, Any] | None = None,
    ) -> None:
        self.send("event", run_id, t_s, kind, message, data)

    def send_status(self) -> None:
        live = self.live
        status: dict[str, Any] = {"state": "idle" if live is None else "running", "rig": None}
        if live is not None:
            status["run_id"] = live.spec.run_id
            status["rig"] = asdict(live.rig.info)
            status["t_s"] = live.loop.t_s
            status["realtime"] = live.spec.realtime
            status["rate_hz"] = live.spec.settings.rate_hz
            status.update(self._loop_stats(live))
        elif self.serial_rig is not None:
            status["rig"] = asdict(self.serial_rig.info)
        status["last_run"] = self.last_run
        status["scheduler"] = self.scheduler
        self.last_status_s = time.perf_counter()
        self.send("status", status)

    @staticmethod
    def _loop_stats(live: _Live) -> dict[str, Any]:
        """Steps, achieved rate and (real time) jitter p99, missed deadlines; dropped frames."""
        stats: dict[str, Any] = {"steps": live.loop.steps_done}
        if live.pacer is not None:
            stats.update(live.pacer.stats())
        else:
            elapsed = time.perf_counter() - live.started_s
            stats["achieved_rate_hz"] = live.loop.steps_done / elapsed if elapsed else 0.0
        dropped = getattr(getattr(live.rig, "stats", None), "frames_dropped", None)
        stats["frames_dropped"] = dropped
        return stats

    def send(self, *message: Any) -> None:
        try:
            self.out.send(message)
        except (BrokenPipeError, EOFError, OSError):
            self.running = False  # the server is gone: vent and leave

    def _close_rigs(self) -> None:
        if self.live is not None:
            self.live.rig.close()
        if self.serial_rig is not None:
            self.serial_rig.close()


def worker_main(commands: Connection, out: Connection, config: WorkerConfig) -> None:
    """Process entry point (multiprocessing spawn target)."""
    worker = Worker(commands, out, config)
    raise_priority(config.nice)
    worker.scheduler = set_scheduler(0)
    worker.serve()
