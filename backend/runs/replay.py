"""A stored run again: its RunConfig on the simulated rig, with its live changes at their steps.

The plan of a replay is read from what the source run stored, nothing else:

    config     the source's RunConfig with rig "sim", realtime off, and duration_s the steps the
               source ran (n / rate_hz, so RunConfig.n_steps = round(n / rate · rate) = n),
               less those its resumes lengthened it by (the replay's resumes add them again)
    timeline   each `gains`, `mode`, `continue`, `suspend` and `resume` event, in the order
               stored, at the control step it took effect at: its data's `step` (written by
               the worker), or round(t_s · rate_hz) for events stored before the step was
               (t_s = step · dt exactly, so the two agree)
    ending     how the source ended, if not `completed`: after its last step the replay ends
               with the source's status and the event that ended it (a `stop`, an `estop`, a
               `safety` trip or a `fault`), its reason saying which run's end it replays

A replay of a simulated run uses the same seed, object, options and profile, so the worker
computes the same floats in the same order: its samples equal the source's bit for bit
(backend.analysis.sample_difference measures it). A serial run replays on its configuration's
simulated rig: the simulation of that run, not its measurement.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sqlmodel import Session

from backend.db import crud
from backend.db.models import LIVE_STATUSES, Event, Run
from backend.runconfig.model import RunConfig
from backend.runconfig.timeline import TimelineChange, TimelineEnd
from backend.storage.reads import extent
from backend.worker.messages import SET_GAINS_FIELDS

#: The events that changed a live run, in what the worker stores with them.
TIMELINE_KINDS = ("gains", "mode", "continue", "suspend", "resume")
#: The events that end a run other than by completing it, and what a replay's reason calls each.
ENDING_KINDS = {
    "stop": "stop",
    "estop": "emergency stop",
    "safety": "safety trip",
    "fault": "fault",
    "suspend_timeout": "suspension held past max_hold_s",
}


class ReplayRefusedError(ValueError):
    """The run cannot be replayed (live, no configuration, no samples): 409 or 422."""

    def __init__(self, message: str, status_code: int = 422) -> None:
        super().__init__(message)
        self.status_code = status_code


@dataclass(frozen=True)
class ReplayPlan:
    """source: the run's own RunConfig; config: the replay's (simulated rig, steps run);
    ending: how the replay ends after `steps` (None: it completes, as its source did)."""

    source_run_id: int
    source: RunConfig
    config: RunConfig
    timeline: tuple[TimelineChange, ...]
    steps: int
    ending: TimelineEnd | None = None


def event_step(event: Event, rate_hz: float) -> int:
    """The control step a live change took effect at."""
    data = event.data or {}
    if isinstance(data.get("step"), int):
        return int(data["step"])
    if event.t_s is None:
        raise ReplayRefusedError(f"event {event.id} ({event.kind}) has neither a step nor a time")
    return round(event.t_s * rate_hz)


def timeline_change(event: Event, rate_hz: float) -> TimelineChange:
    """One stored `gains` or `mode` event as the change the worker applies again."""
    data = event.data or {}
    step = event_step(event, rate_hz)
    if event.kind == "continue":
        return TimelineChange(step, resume=True, operator=str(data.get("operator", "")))
    if event.kind == "suspend":
        why = {"condition": str(data["condition"]), "why": str(data["why"])}
        return TimelineChange(step, suspend=why)
    if event.kind == "resume":
        held = {"periods": int(data["periods"]), "extended_steps": int(data["extended_steps"])}
        return TimelineChange(step, unsuspend=held)
    if event.kind == "mode":
        return TimelineChange(
            step,
            mode=str(data["mode"]),
            trajectory=dict(data["trajectory"]),
            admittance_enabled=bool(data["admittance_enabled"]),
        )
    gains = {name: float(data[name]) for name in SET_GAINS_FIELDS}
    ramp = data.get("ramp_s")
    return TimelineChange(
        step,
        gains=gains,
        ramp_s=None if ramp is None else float(ramp),
        enabled=data.get("enabled"),
    )


def timeline_of(events: list[Event], rate_hz: float, steps: int) -> tuple[TimelineChange, ...]:
    """The live changes of a run, in stored order, that took effect before its last step."""
    changes = []
    for event in events:
        if event.kind not in TIMELINE_KINDS:
            continue
        try:
            change = timeline_change(event, rate_hz)
        except (KeyError, TypeError, ValueError) as exc:
            raise ReplayRefusedError(
                f"event {event.id} ({event.kind}) cannot be replayed: its data lack {exc}"
            ) from None
        if change.step < steps:
            changes.append(change)
    return tuple(changes)


def replay_ending(run: Run, events: list[Event], steps: int) -> TimelineEnd | None:
    """How the replay of `run` (which ran `steps`) ends: None when the source completed, else
    the source's status with the last event of an ENDING_KINDS kind (none when it was, say,
    interrupted), its reason naming the source, its step and what the source said."""
    if run.status == "completed":
        return None
    data: dict[str, Any] = {"replays_run_id": run.id}
    ended_by = next((e for e in reversed(events) if e.kind in ENDING_KINDS), None)
    if ended_by is None:
        kind, what, said = None, f"end ({run.status})", run.reason
    else:
        kind, what, said = ended_by.kind, ENDING_KINDS[ended_by.kind], ended_by.message
        data["source_event_id"] = ended_by.id
    reason = f"replays run {run.id}'s {what} at step {steps}" + (f": {said}" if said else "")
    return TimelineEnd(run.status, reason[:2000], kind, data)


def replay_config(source: RunConfig, steps: int) -> RunConfig:
    """The source's configuration on the simulated rig, as fast as possible, for `steps`."""
    return source.model_copy(
        update={"rig": "sim", "realtime": False, "duration_s": steps / source.rate_hz}
    )


def plan_replay(session: Session, run_id: int) -> ReplayPlan:
    """The replay of stored run `run_id`; LookupError if there is none, ReplayRefusedError when
    it cannot be replayed."""
    run: Run | None = crud.get_run(session, run_id=run_id)
    if run is None:
        raise LookupError(f"run {run_id} not found")
    if run.status in LIVE_STATUSES:
        raise ReplayRefusedError(f"run {run_id} is {run.status}: replay it once it has ended", 409)
    if run.config is None:
        raise ReplayRefusedError(f"run {run_id} has no stored configuration to replay")
    try:
        source = RunConfig.from_dict(run.config)
    except ValueError as exc:
        raise ReplayRefusedError(f"run {run_id}'s stored configuration is invalid: {exc}") from None
    held = extent(session.connection(), run_id=run_id)
    if held is None:
        raise ReplayRefusedError(f"run {run_id} has no samples: there is nothing to replay")
    steps = held.end_step  # the steps it ran, gaps included (a replay fills them in)
    events = list(crud.list_events(session, run_id=run_id))
    timeline = timeline_of(events, source.rate_hz, steps)
    ending = replay_ending(run, events, steps)
    # a resume lengthens the run again in the replay: its duration is the steps without them
    lengthened = sum(int(c.unsuspend.get("extended_steps", 0)) for c in timeline if c.unsuspend)
    config = replay_config(source, steps - lengthened)
    return ReplayPlan(run_id, source, config, timeline, steps, ending)


def replay_meta(run: Run, body: dict[str, Any]) -> dict[str, Any]:
    """The new run's name, operator and notes (the request's, else from the source)."""
    name = body.get("name") or f"replay of run {run.id}" + (f" ({run.name})" if run.name else "")
    return {
        "name": name[:200],
        "operator": body.get("operator") or run.operator,
        "notes": body.get("notes") or "",
        "object": run.object,
        "mode": run.mode,
    }
