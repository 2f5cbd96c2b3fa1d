"""A protocol in the loop: entering each step at the control step its ProtocolClock says.

Entering step i before control step k does what an operator's live changes do, through the
same calls (so a protocol's transitions and a live switch cannot differ):

    the wave      loop.set_trajectory(step.wave(seed_i)): DesiredMotion's switch without a jump
    admittance    loop.set_admittance_enabled / loop.set_gains: faded and ramped over the
                  run's gain ramp
    a vented hold rig.vent() once at its start; the loop then commands nothing until the hold
                  ends, and the inner law's estimates are reset (they followed no command)

Each entry is recorded as a StepTransition (the worker stores it as a `step` event).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from controller.laws.admittance import AdmittanceGains
from controller.motion.protocol import ProtocolClock, step_seed, vents, waits
from controller.motion.trajectory import Wave


class SteppedLoop(Protocol):
    """What entering a step asks of the loop (loop.closed_loop.ClosedLoop)."""

    def set_trajectory(self, trajectory: Wave) -> None: ...

    def set_gains(self, gains: AdmittanceGains, ramp_s: float | None = None) -> None: ...

    def set_admittance_enabled(self, enabled: bool) -> None: ...

    @property
    def vented(self) -> bool: ...

    def vent(self) -> None: ...

    def unvent(self) -> None: ...


@dataclass(frozen=True)
class StepTransition:
    """Step `index` (named `name`, of `kind`) took effect before control step `step`."""

    index: int
    name: str
    kind: str
    step: int
    waits: bool
    vent: bool
    note: str


class ProtocolProgress:
    """The protocol state of one loop: its clock, its seed, and the transitions not yet taken
    by the worker."""

    def __init__(self, clock: ProtocolClock, seed: int) -> None:
        self.clock = clock
        self.seed = seed
        self._pending: list[StepTransition] = []

    def before_step(self, loop: SteppedLoop, k: int) -> None:
        """Enter the step due at control step k, if one is."""
        index = self.clock.due(k)
        if index is None:
            return
        step = self.clock.protocol.steps[index]
        self.clock.enter(index, k)
        if loop.vented:  # leaving a vented hold: the law's estimates followed no command
            loop.unvent()
        loop.set_trajectory(step.wave(step_seed(self.seed, index)))
        if step.gains is not None:
            loop.set_gains(step.gains)
        if step.admittance is not None:
            loop.set_admittance_enabled(step.admittance)
        if vents(step):
            loop.vent()
        self._pending.append(
            StepTransition(
                index=index,
                name=step.name,
                kind=step.kind,
                step=k,
                waits=waits(step),
                vent=vents(step),
                note=step.note,
            )
        )

    def take(self) -> list[StepTransition]:
        pending, self._pending = self._pending, []
        return pending
