"""A run's live changes as data, and the one way each is applied to a loop.

The worker applies an operator's gain change or mode switch with these functions; a replay
(in the worker) and a twin (backend.twin) apply the stored ones again, just before the control
step each took effect at, in the order they were stored. Applying them in one place is what
makes a replay equal to its source: the same calls on the same loop state. A replay also ends
as its source did (TimelineEnd): a stop, an e-stop or a trip at the step the source ended at.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from backend.runconfig.model import parse_wave
from controller.laws.admittance import AdmittanceGains
from loop.closed_loop import ClosedLoop
from loop.suspension import NO_STEPS, VENTING


@dataclass(frozen=True)
class TimelineChange:
    """A live change to apply just before control step `step`: gains (with their ramp and
    on/off), a mode with its wave and admittance on/off, or an operator's continue of a
    protocol's hold (resume, with who continued it)."""

    step: int
    gains: dict[str, float] | None = None
    ramp_s: float | None = None
    enabled: bool | None = None
    mode: str | None = None
    trajectory: dict[str, Any] | None = None
    admittance_enabled: bool | None = None
    resume: bool = False
    operator: str = ""
    #: A suspension to apply ({condition, why}), and one to end ({periods}: how long a
    #: replayed link loss holds, in control periods, before it resumes).
    suspend: dict[str, Any] | None = None
    unsuspend: dict[str, Any] | None = None


@dataclass(frozen=True)
class TimelineEnd:
    """How a replay ends after its last step, as its source did: the run's status and reason,
    and the event the worker stores with them (kind None: none, e.g. the source was
    interrupted). The worker adds the step to event_data."""

    status: str
    reason: str
    event_kind: str | None
    event_data: dict[str, Any]


def apply_mode(loop: ClosedLoop, trajectory: dict[str, Any], admittance_enabled: bool) -> None:
    """Switch the wave without a jump and fade the admittance in or out
    (controller.motion.desired)."""
    loop.set_trajectory(parse_wave(trajectory))
    loop.set_admittance_enabled(admittance_enabled)


def apply_gains(
    loop: ClosedLoop, gains: dict[str, Any], ramp_s: float | None, enabled: bool | None
) -> None:
    """New admittance gains ramped over ramp_s (None: the run's ramp), then on/off if given.
    Raises ValueError (nothing changed) for gains the filter cannot run."""
    loop.set_gains(AdmittanceGains(**gains), ramp_s)
    if enabled is not None:
        loop.set_admittance_enabled(enabled)


def apply_change(loop: ClosedLoop, change: TimelineChange) -> None:
    """A stored change, a mode before gains (in a live run the pipe, which carries modes, is
    serviced before the gains mailbox)."""
    if change.mode is not None and change.trajectory is not None:
        apply_mode(loop, change.trajectory, bool(change.admittance_enabled))
    if change.gains is not None:
        apply_gains(loop, change.gains, change.ramp_s, change.enabled)
    if change.resume and loop.protocol is not None:
        loop.protocol.clock.request_continue()
    apply_suspension(loop, change)


def apply_suspension(loop: ClosedLoop, change: TimelineChange) -> None:
    """A stored suspension or resume, for a twin (which has no worker to hold for it): a lost
    link's periods pass on the rig's clock with no step, then it resumes; a hold of steps
    resumes at its stored step (its held steps are the loop's own, at rest)."""
    if change.suspend is not None and loop.held is None:
        condition = str(change.suspend["condition"])
        loop.suspend(vent=condition in VENTING, condition=condition)
    if change.unsuspend is not None and loop.held is not None:
        if loop.held.condition in NO_STEPS:
            for _ in range(int(change.unsuspend["periods"])):
                loop.rig.advance(loop.settings.dt_s)
        loop.resume()


def by_step(timeline: Iterable[TimelineChange]) -> dict[int, list[TimelineChange]]:
    """The changes grouped by the step they apply before, each group in its stored order."""
    grouped: dict[int, list[TimelineChange]] = {}
    for change in timeline:
        grouped.setdefault(change.step, []).append(change)
    return grouped
