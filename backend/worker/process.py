"""The worker process: receives commands, runs one closed loop at a time, sends batches out.

Request handlers never touch the rig: this process owns it. The emergency stop has a channel
of its own (backend.worker.channels): the worker waits on it together with the command pipe
while idle and inside every pacer wait, and reads its word before every step, so it vents at
once while waiting and within one step otherwise, then acknowledges. Gains come through a
one-slot mailbox read before every step. One clock paces a real-time run: this worker's
DeadlinePacer, whose poll also services the serial line (the SerialRig runs with an external
clock and does not wait in `advance`). A sample with a non-finite value is never sent: the rig
is vented and the run fails, saying which field.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import time
from dataclasses import asdict
from multiprocessing.connection import Connection, wait
from typing import Any

import numpy as np

from backend.heap import freeze_long_lived
from backend.runconfig.timeline import TimelineChange, apply_gains, apply_mode
from backend.worker.channels import GainsMailbox, WorkerEstop
from backend.worker.loop_state import WorkerRun, first_bad_field, loop_stats
from backend.worker.messages import (
    AbortRun,
    Command,
    ContinueHold,
    Ended,
    Message,
    PauseRun,
    RunSpec,
    Samples,
    SetGains,
    SetMode,
    Shutdown,
    Started,
    StartRun,
    Status,
    StopRun,
    WorkerConfig,
    WorkerEvent,
    pack_row,
)
from backend.worker.protocol_events import (
    continue_event,
    protocol_status,
    step_event,
    timed_out_reason,
)
from backend.worker.rigs import make_serial_rig, make_sim_rig
from backend.worker.scheduling import raise_priority, set_scheduler
from backend.worker.suspension import Suspension
from hardware.errors import RigConnectionError, RigError, SafetyLimitError, SensorFaultError
from hardware.pacing import Stall
from hardware.rig import Rig
from loop.closed_loop import Sample
from loop.suspension import NO_STEPS

log = logging.getLogger(__name__)

#: Longest wait on the serial line inside a pacer wait: the pipe and the e-stop word are looked
#: at least this often even when no frame arrives (frames arrive every 5 ms at 200 Hz anyway).
LINE_SLICE_S = 0.005


class Worker:
    """One worker: `serve()` until Shutdown or the server's end of the pipe closes."""

    def __init__(
        self,
        commands: Connection,
        out: Connection,
        config: WorkerConfig,
        estop: WorkerEstop,
        gains: GainsMailbox,
    ) -> None:
        self.commands, self.out, self.config = commands, out, config
        self.estop, self.gains = estop, gains
        self.live: WorkerRun | None = None
        self.serial_rig: Rig | None = None
        self.running = True
        self.last_status_s = 0.0
        self.last_run: dict[str, Any] | None = None
        self.scheduler = ""

    def serve(self) -> None:
        self.estop.setup()
        self.send_status()
        while self.running:
            if self.estop.pending():
                self.emergency_stop()
            elif self.live is None:
                self.wait_inputs(self.config.status_period_s)
            else:
                self.step()
            if time.perf_counter() - self.last_status_s > self.config.status_period_s:
                self.send_status()
        self._close_rigs()

    # -- inputs ---------------------------------------------------------------------------

    def wait_inputs(self, timeout_s: float) -> None:
        """Wait up to timeout_s for a command or an e-stop, then service all that is pending."""
        with contextlib.suppress(OSError):
            wait([self.commands, self.estop.fileno()], timeout_s)
        self.service_inputs()

    def service_inputs(self) -> None:
        """The e-stop first, then every command waiting in the pipe (never blocks)."""
        if self.estop.pending():
            self.emergency_stop()
        try:
            while self.running and self.commands.poll(0.0):
                self.handle(self.commands.recv())
                if self.estop.pending():
                    self.emergency_stop()
        except (EOFError, OSError):
            self.server_gone()

    def pacer_poll(self, timeout_s: float) -> bool:
        """The pacer's poll: service inputs (and the serial line) for up to timeout_s; True when
        the run ended meanwhile (stop, e-stop, a fault on the line), so the wait ends."""
        live = self.live
        if live is None:
            return True
        if live.line is None:
            self.wait_inputs(timeout_s)
        else:
            self.service_inputs()
            if self.live is live:
                try:
                    live.line(min(timeout_s, LINE_SLICE_S))
                except (RigConnectionError, SensorFaultError) as exc:
                    self.transient(live, exc)
                except RigError as exc:
                    self.loop_error(live, exc)
        return self.live is not live

    def handle(self, command: Command) -> None:
        match command:
            case Shutdown():
                self.running = False
                if self.live is not None:
                    self.end("interrupted", "the server shut down during the run")
            case StartRun(spec=spec, estop_seq=seq) if self.estop.handled > seq:
                why = "emergency stop before the run started: it was not started"
                self.send(Ended(spec.run_id, "aborted", why, 0))
            case StartRun(spec=spec):
                self.start(spec)
            case StopRun(run_id=run_id, reason=reason, requested_s=asked, operator=who) if (
                self._is_live(run_id)
            ):
                # an event like every other operator action: who, at which run time
                stop = {"operator": who}
                self.end("stopped", reason, "stop", stop_requested_s=asked, event_data=stop)
            case AbortRun(run_id=run_id, reason=reason, event_kind=kind) if self._is_live(run_id):
                self.end("aborted", reason, kind)
            case SetMode() if self._is_live(command.run_id):
                self.set_mode(command)
            case ContinueHold(run_id=run_id, operator=who) if self._is_live(run_id):
                assert self.live is not None
                self.continue_hold(self.live, who)
            case PauseRun(run_id=run_id, operator=who, resume=go_on) if self._is_live(run_id):
                assert self.live is not None
                self.pause(self.live, who, go_on)
            case _:
                text = f"{type(command).__name__} ignored: its run is not live"
                self.event(kind="error", message=text, run_id=None)

    def _is_live(self, run_id: int) -> bool:
        return self.live is not None and self.live.spec.run_id == run_id

    def server_gone(self) -> None:
        """The server's end of the pipe closed: vent and leave."""
        if self.live is not None:
            self.live.rig.vent()
        self.running = False

    # -- operations -----------------------------------------------------------------------

    def start(self, spec: RunSpec) -> None:
        if self.live is not None:
            self.send(Ended(spec.run_id, "failed", "a run is already live in the worker", 0))
            return
        try:
            rig = self._rig_for(spec)
            live = WorkerRun(spec, rig)
            self.live = live
        except (RigError, ValueError, OSError, ArithmeticError) as exc:
            self.send(Ended(spec.run_id, "failed", f"could not start the rig: {exc}", 0))
            return
        if spec.realtime:
            self.scheduler = set_scheduler(self.config.rt_priority)
        info = asdict(rig.info)
        self.send(Started(spec.run_id, info))
        facts = {
            "rig": info,
            "pressure_measured": live.loop.pressure_measured,
            "declared_delay_s": live.loop.delay_s,  # what the controller compensates
        }
        text = f"run started on the {info['kind']} rig"
        self.event(t_s=0.0, kind="start", message=text, run_id=spec.run_id, data=facts)

    def emergency_stop(self) -> None:
        """Vent now, whatever the state, acknowledge, then end a live run `aborted`."""
        seq = self.estop.pending()
        live = self.live
        # The real rig first (it is open, idle, even while a simulated replay is live), then the
        # live run's own rig if it is another one.
        rigs = [self.serial_rig] if self.serial_rig is not None else []
        if live is not None and live.rig is not self.serial_rig:
            rigs.append(live.rig)
        outcome, said = "no_rig", "no rig was open"
        for rig in rigs:
            try:
                rig.vent()
                if outcome == "no_rig":
                    outcome, said = "vented", "the rig was vented"
            except Exception as exc:  # the server says so; a serial rig's watchdog still vents
                log.exception("emergency stop: rig.vent() failed")
                outcome, said = "vent_failed", f"venting failed ({type(exc).__name__}: {exc})"
        run_id = None if live is None else live.spec.run_id
        self.estop.acknowledge(seq, outcome=outcome, run_id=run_id)
        if live is not None:
            self.end("aborted", f"emergency stop by the operator: {said}")

    def set_gains(self, live: WorkerRun, command: SetGains) -> None:
        t_s = live.loop.t_s
        gains = command.gains()
        try:
            apply_gains(live.loop, gains, command.ramp_s, command.enabled)
        except (ValueError, ArithmeticError) as exc:
            text = f"gains refused: {exc}"
            self.event(t_s=t_s, kind="error", message=text, run_id=live.spec.run_id)
            return
        data: dict[str, Any] = {**gains, "ramp_s": command.ramp_s}
        data["enabled"] = live.loop.admittance_enabled
        data["step"] = live.loop.steps_done  # the control step it took effect at (a replay's)
        text = "admittance gains changed (ramped)"
        self.event(t_s=t_s, kind="gains", message=text, run_id=live.spec.run_id, data=data)

    def set_mode(self, command: SetMode) -> None:
        live = self.live
        assert live is not None
        t_s = live.loop.t_s
        apply_mode(live.loop, command.trajectory, command.admittance_enabled)
        data = {
            "mode": command.mode,
            "trajectory": command.trajectory,
            "admittance_enabled": live.loop.admittance_enabled,
            # The new wave's clock reads zero at this run time (it continues without a jump).
            "trajectory_origin_s": live.loop.trajectory_origin_s,
            "step": live.loop.steps_done,  # the control step it took effect at (a replay's)
        }
        text = f"mode changed to {command.mode}"
        self.event(t_s=t_s, kind="mode", message=text, run_id=live.spec.run_id, data=data)

    def continue_hold(self, live: WorkerRun, operator: str) -> None:
        """An operator continues the hold the protocol waits in: the next step is entered
        before the next control step (an event says who and when, or why nothing happened)."""
        said = continue_event(live.loop, operator)
        run_id, t_s = live.spec.run_id, live.loop.t_s
        if said is None:
            text = "continue ignored: the run is not waiting in a hold"
            self.event(t_s=t_s, kind="error", message=text, run_id=run_id)
            return
        text, data = said
        self.event(t_s=t_s, kind="continue", message=text, run_id=run_id, data=data)
        self.send_status()

    def replay_change(self, live: WorkerRun, change: TimelineChange) -> None:
        """A replayed live change, through the same calls (and events) as the original. A mode
        goes first: in a live run the pipe (modes) is serviced before the gains mailbox."""
        run_id = live.spec.run_id
        if change.suspend is not None:
            self.suspend(live, str(change.suspend["condition"]), str(change.suspend["why"]))
        held = live.suspension
        if change.unsuspend is not None and held is not None:
            periods = int(change.unsuspend["periods"])
            if held.condition in NO_STEPS:
                held.replay_periods = periods  # held_step holds them, probing, then resumes
            else:  # its steps were held: it resumes before this one, as its source did
                held.periods = periods
                self.resume(live, held)
        if change.resume:
            self.continue_hold(live, change.operator)
        if change.mode is not None and change.trajectory is not None:
            enabled = bool(change.admittance_enabled)
            self.set_mode(SetMode(run_id, change.mode, change.trajectory, enabled))
        if change.gains is not None:
            command = SetGains(run_id, **change.gains, ramp_s=change.ramp_s, enabled=change.enabled)
            self.set_gains(live, command)

    # -- the loop -------------------------------------------------------------------------

    def step(self) -> None:
        live = self.live
        assert live is not None
        self.service_inputs()
        if self.live is not live:
            return
        gains = self.gains.take()
        if gains is not None and gains.run_id == live.spec.run_id:
            self.set_gains(live, gains)
        # popped: a link lost holds at one step for many periods, and applies its changes once
        for change in live.timeline.pop(live.loop.steps_done, ()):
            self.replay_change(live, change)
        if live.suspension is not None:
            self.held_step(live, live.suspension)
        else:
            self.control_step(live)
        if self.live is not live:
            return
        if live.loop.done:
            self.finish(live)
            return
        now = time.perf_counter()
        if live.n_batch == live.batch.shape[0] or (
            live.pacer is not None and now - live.last_flush_s > live.spec.flush_s
        ):
            self.flush()
        if live.pacer is not None and live.pacer.wait(self.pacer_poll):
            stall = live.pacer.take_stall()
            if stall is not None:
                self.report_stall(live, stall)

    def control_step(self, live: WorkerRun) -> None:
        """One control step; a transient a watched run can hold through suspends it."""
        try:
            sample = live.loop.step()
        except (RigConnectionError, SensorFaultError) as exc:
            self.transient(live, exc)
            return
        except (RigError, ValueError, ArithmeticError) as exc:
            self.loop_error(live, exc)
            return
        for transition in live.loop.take_transitions():
            text, data = step_event(live.loop, transition)
            t_s = transition.step * live.loop.settings.dt_s
            self.event(t_s=t_s, kind="step", message=text, run_id=live.spec.run_id, data=data)
        row = live.batch[live.n_batch]
        pack_row(row, sample)
        if not np.isfinite(row).all():
            live.rig.vent()
            why = f"non-finite {first_bad_field(row)} at step {live.loop.steps_done - 1}"
            self.end("failed", f"{why}: the rig was vented; the step was not stored", "fault")
            return
        live.n_batch += 1
        tripped = None if live.watch is None else live.watch.trip(sample)
        if tripped is not None:
            self.suspend(live, *tripped)

    def transient(self, live: WorkerRun, exc: RigConnectionError | SensorFaultError) -> None:
        """A lost link or a failed sensor, from a step or from servicing the line between
        steps: a watched run suspends (held already: its probes watch the rig from now on);
        an unwatched one ends as a fault."""
        condition = "sensor_fault" if isinstance(exc, SensorFaultError) else "link_lost"
        if live.watch is None:
            self.loop_error(live, exc)
        elif live.suspension is not None:
            if condition == "link_lost":  # no steps from now on: a read probes the link
                live.suspension.condition = condition
        elif condition == "sensor_fault":
            self.suspend(live, condition, f"a sensor failed: {exc}")
        else:
            self.suspend(live, condition, f"the link was lost ({exc})")

    def suspend(self, live: WorkerRun, condition: str, why: str) -> None:
        """Hold the rig safe (backend.worker.suspension): the run stays live, `suspended`."""
        step = live.loop.steps_done
        held = Suspension(condition, why, since_step=step)
        try:
            live.loop.suspend(vent=held.vent, condition=condition)
        except RigError:
            log.exception("venting for a suspension failed")  # a serial watchdog vents anyway
        live.suspension = held
        data = {"step": step, "condition": condition, "vent": held.vent, "why": why}
        self.event(
            t_s=live.loop.t_s, kind="suspend", message=f"suspended: {why}",
            run_id=live.spec.run_id, data=data,
        )  # fmt: skip
        self.send_status()

    def held_step(self, live: WorkerRun, held: Suspension) -> None:
        """One period of a suspension: the rig held (a read probed, or a step at rest), the
        condition looked at, and the run resumed or aborted when it is time."""
        dt = live.loop.settings.dt_s
        held.periods += 1
        policy = live.spec.config.suspension
        if live.watch is not None and held.periods * dt > policy.max_hold_s:
            why = (
                f"suspended ({held.why}) for longer than max_hold_s = {policy.max_hold_s:g} s: "
                "aborted; the rig was vented"
            )
            self.end("aborted", why, "suspend_timeout", event_data={"step": live.loop.steps_done})
            return
        sample, finite = None, False
        if held.condition in NO_STEPS:
            finite = self._probe(live)
            with contextlib.suppress(RigError):  # an unreachable rig is what the hold is for
                live.rig.advance(dt)  # rig time passes (a serial rig's clock is the pacer's)
        else:
            sample, finite = self._held_sample(live, held)
        if self.live is not live:
            return
        if held.replay_periods is not None:  # a replay: its source's hold, period for period
            if held.periods >= held.replay_periods:
                self.resume(live, held)
            return
        if live.watch is None:
            return  # a replay's hold of steps ends at its stored resume
        held.clear_periods = held.clear_periods + 1 if held.clear(sample, finite, live.watch) else 0
        ready = held.operator_resumed or held.clear_periods * dt >= policy.resume_after_s
        if ready and (held.condition != "paused" or held.operator_resumed):
            self.resume(live, held)

    def _probe(self, live: WorkerRun) -> bool:
        """Whether the rig answers with a reading that is all numbers."""
        try:
            reading = live.rig.read()
        except RigError:
            return False
        values = [reading.disp_m, reading.force_n, reading.pressure_pa]
        return all(v is None or np.isfinite(v).all() for v in values)

    def _held_sample(self, live: WorkerRun, held: Suspension) -> tuple[Sample | None, bool]:
        """A step at rest during a hold; its sample stored when it is finite."""
        try:
            sample = live.loop.step()
        except (RigConnectionError, SensorFaultError) as exc:  # probe it from now on
            held.condition = "sensor_fault" if isinstance(exc, SensorFaultError) else "link_lost"
            live.rig.advance(live.loop.settings.dt_s)
            return None, False
        except (RigError, ValueError, ArithmeticError) as exc:
            self.loop_error(live, exc)
            return None, False
        row = live.batch[live.n_batch]
        pack_row(row, sample)
        if not np.isfinite(row).all():
            held.dropped += 1
            return sample, False
        live.n_batch += 1
        return sample, True

    def resume(self, live: WorkerRun, held: Suspension) -> None:
        dt = live.loop.settings.dt_s
        extended = live.loop.resume()
        live.suspension = None
        data = {
            "step": live.loop.steps_done,
            "condition": held.condition,
            "periods": held.periods,
            "held_s": held.periods * dt,
            "held_steps": live.loop.steps_done - held.since_step,
            "extended_steps": extended,
            "not_stored": held.dropped,
        }
        text = (
            f"resumed after {held.periods * dt:.2f} s held ({held.condition}), at the start of "
            "the cycle it was in"
        )
        self.event(t_s=live.loop.t_s, kind="resume", message=text, run_id=live.spec.run_id,
                   data=data)  # fmt: skip
        self.send_status()

    def pause(self, live: WorkerRun, operator: str, resume: bool) -> None:
        held = live.suspension
        who = operator or "the operator"
        # a pause of a held run, or a resume of one not paused, changes nothing: said in an
        # event of its own kind, not an alarm (nothing went wrong; a second click did nothing)
        if resume:
            if held is None or held.condition != "paused":
                text = "resume ignored: the run is not paused"
                self.event(t_s=live.loop.t_s, kind="ignored", message=text,
                           run_id=live.spec.run_id)  # fmt: skip
                return
            held.operator_resumed = True
            return
        if held is not None:
            text = f"pause ignored: the run is already suspended ({held.condition})"
            self.event(t_s=live.loop.t_s, kind="ignored", message=text, run_id=live.spec.run_id)
            return
        self.suspend(live, "paused", f"paused by {who}")

    def report_stall(self, live: WorkerRun, stall: Stall) -> None:
        """The loop stood still (stopped, starved): an event at the step it resumes with, and a
        status at once (the server said `stalled` while none came)."""
        step = live.loop.steps_done
        text = (
            f"the control loop stalled {stall.late_s:.3f} s before step {step} "
            f"(t = {live.loop.t_s:.3f} s): {stall.missed_steps} deadlines missed, the schedule "
            "restarted from now; the run's clock counts steps and did not see the stall"
        )
        data = {"step": step, "late_s": stall.late_s, "missed_steps": stall.missed_steps}
        self.event(
            t_s=live.loop.t_s, kind="stall", message=text, run_id=live.spec.run_id, data=data
        )
        self.send_status()

    def finish(self, live: WorkerRun) -> None:
        """The last step is done: `completed`, or a replay ends as its source did (its e-stop
        or stop at this step, with that event, the step in its data)."""
        ending = live.spec.ending
        timed_out = timed_out_reason(live.loop)
        if ending is None and timed_out is not None:
            self.end("stopped", timed_out, "stop", event_data={"step": live.loop.steps_done})
            return
        if ending is None:
            self.end("completed", "")
            return
        data = {**ending.event_data, "step": live.loop.steps_done}
        self.end(ending.status, ending.reason, ending.event_kind, event_data=data)

    def loop_error(self, live: WorkerRun, exc: Exception) -> None:
        if isinstance(exc, SafetyLimitError):
            self.end("aborted", str(exc), "safety")
            return
        try:
            live.rig.vent()
        except RigError:
            log.exception("vent after a fault failed")
        self.end("failed", f"{type(exc).__name__}: {exc}", "fault")

    def flush(self) -> None:
        live = self.live
        assert live is not None
        if live.n_batch:
            batch = live.batch[: live.n_batch].copy()
            self.send(Samples(live.spec.run_id, live.batch_start, batch, time.time()))
            live.batch_start += live.n_batch
            live.n_batch = 0
        live.last_flush_s = time.perf_counter()

    def end(
        self,
        status: str,
        reason: str,
        event_kind: str | None = None,
        stop_requested_s: float | None = None,
        event_data: dict[str, Any] | None = None,
    ) -> None:
        live = self.live
        assert live is not None
        self.flush()
        try:
            live.rig.vent()
            if live.rig is not self.serial_rig:
                live.rig.close()
        except RigError:
            log.exception("venting at the end of run %s failed", live.spec.run_id)
        run_id, t_s = live.spec.run_id, live.loop.t_s
        if event_kind is not None:
            self.event(t_s=t_s, kind=event_kind, message=reason, run_id=run_id, data=event_data)
        self.last_run = {"run_id": run_id, "status": status, "scheduler": self.scheduler}
        self.last_run.update(loop_stats(live))
        if stop_requested_s is not None:  # from the request to the vent, one clock for both
            self.last_run["stop_latency_ms"] = (time.monotonic() - stop_requested_s) * 1e3
        if live.spec.realtime:
            self.scheduler = set_scheduler(0)
        self.live = None
        self.send_status()
        self.send(Ended(run_id, status, reason, live.batch_start))  # the steps sent out

    # -- plumbing -------------------------------------------------------------------------

    def _rig_for(self, spec: RunSpec) -> Rig:
        """The run's rig as its RunConfig says: a simulated rig of its own (a replay on a
        serial service too), or the service's serial rig, opened once and kept."""
        if spec.config.rig == "sim":
            return make_sim_rig(spec.config)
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
        *,
        t_s: float | None = None,
        kind: str,
        message: str,
        run_id: int | None,
        data: dict[str, Any] | None = None,
    ) -> None:
        self.send(WorkerEvent(t_s=t_s, kind=kind, message=message, run_id=run_id, data=data))

    def send_status(self) -> None:
        live = self.live
        status: dict[str, Any] = {"state": "idle" if live is None else "running", "rig": None}
        if live is not None:
            status["run_id"] = live.spec.run_id
            status["rig"] = asdict(live.rig.info)
            status["t_s"] = live.loop.t_s
            status["realtime"] = live.spec.realtime
            status["rate_hz"] = live.spec.config.rate_hz
            status["protocol"] = protocol_status(live.loop)
            held = live.suspension
            status["suspension"] = None if held is None else {
                "condition": held.condition,
                "why": held.why,
                "vent": held.vent,
                "held_s": held.periods * live.loop.settings.dt_s,
            }  # fmt: skip
            status.update(loop_stats(live))
        elif self.serial_rig is not None:
            status["rig"] = asdict(self.serial_rig.info)
        status["last_run"] = self.last_run
        status["scheduler"] = self.scheduler
        self.last_status_s = time.perf_counter()
        self.send(Status(status))

    def send(self, message: Message) -> None:
        try:
            self.out.send(message)
        except (BrokenPipeError, EOFError, OSError):
            self.running = False  # the server is gone: vent and leave

    def _close_rigs(self) -> None:
        if self.live is not None:
            self.live.rig.close()
        if self.serial_rig is not None:
            self.serial_rig.close()


def worker_main(
    commands: Connection,
    out: Connection,
    config: WorkerConfig,
    estop: WorkerEstop,
    gains: GainsMailbox,
) -> None:
    """Process entry point (multiprocessing spawn target)."""
    # Ctrl-C in a terminal (and `kill -- -<group>`) signals the whole process group: the server
    # stops this worker itself as it shuts down (it ends the run and vents), and a worker whose
    # server is gone vents and leaves (Worker.server_gone). Dying first of the signal, it was
    # taken for a crash mid-shutdown ("worker process died (exit code -15)") and respawned.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    worker = Worker(commands, out, config, estop, gains)
    raise_priority(config.nice)
    worker.scheduler = set_scheduler(0)
    # What the imports made (about 50,000 objects) is left out of every later collection
    # (backend.heap): a full one over them takes 10 to 15 ms, a missed step at 100 Hz. A guard:
    # the loop keeps few objects, and 60,000 steps measured set off no full collection at all.
    freeze_long_lived(collect_first=True)
    worker.serve()
