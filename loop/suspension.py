"""A suspension in the loop: the ring held at rest through a transient, then the run resumed.

    suspend   the reference relaxes to rest without a jump (a switch to controller.motion.rest),
              under control, or with the rig vented (then nothing is commanded); the wave it
              left and the start of the cycle it was in (on the wave's clock) are kept
    resume    the kept wave again from the start of that cycle, the jump from where the rig is
              blended out as a switch's is (controller.motion.desired.DesiredMotion.resume),
              so the reference fades in from the rig and never steps under control; the run, and
              the protocol step it was in, are lengthened by the control steps held plus the
              part of the cycle played again, so every step still runs its whole duration

Why a suspension starts and ends (a lost link, a sensor fault, an operator's pause, …) is the
worker's business (backend.worker.suspension); this module only holds and resumes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

from controller.motion.desired import DesiredMotion
from controller.motion.rest import Rest
from controller.motion.trajectory import FloatArray, Wave

#: Conditions that vent the rig (the others hold it relaxed under control); a lost link or a
#: faulty sensor holds with no step at all (there is no reading to step with): its periods
#: pass on the rig's clock only.
VENTING = ("link_lost", "sensor_fault", "pressure_following")
NO_STEPS = ("link_lost", "sensor_fault")


class SuspendableLoop(Protocol):
    """What a suspension asks of the loop (loop.closed_loop.ClosedLoop)."""

    desired: DesiredMotion
    controller: Any
    settings: Any
    steps_done: int

    @property
    def t_s(self) -> float: ...

    @property
    def vented(self) -> bool: ...

    def vent(self) -> None: ...

    def unvent(self) -> None: ...

    def set_trajectory(self, trajectory: Wave) -> None: ...


@dataclass(frozen=True)
class Held:
    """A suspension in progress: the wave left, the clock time (s) of the start of the cycle
    it was in, where the run was in that cycle (s), whether the rig is vented for it, and the
    control step it began at."""

    wave: Wave
    cycle_clock_s: float
    into_cycle_s: float
    vent: bool
    since_step: int
    condition: str = ""


def suspend_loop(loop: SuspendableLoop, *, vent: bool, condition: str = "") -> Held:
    wave = loop.desired.trajectory
    clock_s = max(loop.t_s - loop.desired.origin_s, 0.0)
    cycle_clock_s = math.floor(clock_s / wave.period_s) * wave.period_s
    held = Held(wave, cycle_clock_s, clock_s - cycle_clock_s, vent, loop.steps_done, condition)
    loop.set_trajectory(Rest(name="suspended"))
    if vent and not loop.vented:
        loop.vent()
    return held


def resume_loop(loop: SuspendableLoop, held: Held, from_disp_m: FloatArray | None) -> int:
    """Resume (module docstring) from where the rig is (from_disp_m: a vented rig relaxed on
    its own; None: from the reference); returns the control steps the run is lengthened by."""
    if loop.vented and held.vent:
        loop.unvent()
    loop.desired.resume(held.wave, held.cycle_clock_s, loop.t_s, from_disp_m)
    loop.controller.set_cycle(held.wave.period_s, held.wave.start_s, loop.desired.origin_s)
    replayed = round(held.into_cycle_s / loop.settings.dt_s)
    return loop.steps_done - held.since_step + replayed
