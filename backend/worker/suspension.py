"""Suspensions in the worker: the conditions that hold a live run safe instead of ending it,
and when it resumes (modelled on Bluesky's suspenders). The loop holds and resumes
(loop.suspension); this module decides when.

    link_lost           a read raised RigConnectionError: vented (the rig cannot be commanded;
                        a serial rig's firmware vents on its watchdog anyway); no samples while
                        it lasts (there are none); clear once a read succeeds
    sensor_fault        a reading was not a number (loop: SensorFaultError): vented; no samples
                        while it lasts; clear once a reading is all numbers
    pressure_following  the measured pressure stayed pressure_error_pa off its command for
                        pressure_error_s: vented (a supply or regulator fault); clear after
                        resume_after_s (vented, nothing tells: the resumed run tries again)
    soft_force          a force above soft_force_fraction of the hard limit for soft_force_s:
                        relaxed under control; clear once every force is below it
    paused              an operator's pause: relaxed under control; clear when they resume

A condition clear for resume_after_s resumes the run at the start of its cycle; held past
max_hold_s it is aborted. Every period of a hold is paced as a step is, and counted, so a
replay (which applies the stored suspend and resume events instead of watching) holds for the
same periods on the same rig clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from backend.runconfig.suspension import SuspensionConfig
from loop.closed_loop import Sample
from loop.suspension import NO_STEPS, VENTING


@dataclass
class Watch:
    """The conditions watched over a run's samples, with how long each has held (periods)."""

    policy: SuspensionConfig
    dt_s: float
    force_limit_n: float
    measured_pressure: bool
    soft_periods: int = 0
    pressure_periods: int = 0

    @property
    def soft_limit_n(self) -> float:
        return self.policy.soft_force_fraction * self.force_limit_n

    def trip(self, sample: Sample) -> tuple[str, str] | None:
        """(condition, why) of a condition this sample completes, or None."""
        policy = self.policy
        if policy.soft_force_fraction > 0:
            peak = float(np.max(sample.force_n))
            self.soft_periods = self.soft_periods + 1 if peak > self.soft_limit_n else 0
            if self.soft_periods * self.dt_s >= max(policy.soft_force_s, self.dt_s):
                self.soft_periods = 0
                return "soft_force", (
                    f"a force of {peak:.3f} N above the soft limit {self.soft_limit_n:.3f} N "
                    f"for {policy.soft_force_s:g} s"
                )
        if policy.pressure_error_pa is not None and self.measured_pressure:
            error = float(np.max(np.abs(sample.pressure_pa - sample.pressure_cmd_pa)))
            off = error > policy.pressure_error_pa
            self.pressure_periods = self.pressure_periods + 1 if off else 0
            if self.pressure_periods * self.dt_s >= max(policy.pressure_error_s, self.dt_s):
                self.pressure_periods = 0
                return "pressure_following", (
                    f"the pressure stayed {error / 1e3:.1f} kPa from its command for "
                    f"{policy.pressure_error_s:g} s (supply or regulator)"
                )
        return None


@dataclass
class Suspension:
    """A suspension in progress: its condition, why, whether the rig is vented, the control
    step it began at, the periods held and the clear ones in a row, the steps whose samples
    could not be stored; replay_periods: the periods a replayed link loss holds for."""

    condition: str
    why: str
    since_step: int
    periods: int = 0
    clear_periods: int = 0
    dropped: int = 0
    operator_resumed: bool = False
    replay_periods: int | None = None
    data: dict[str, object] = field(default_factory=dict)

    @property
    def vent(self) -> bool:
        return self.condition in VENTING

    def clear(self, sample: Sample | None, finite: bool, watch: Watch) -> bool:
        """Whether the condition is clear after this held period (module docstring)."""
        if self.condition in NO_STEPS:  # a read answered, all numbers
            return finite
        if self.condition == "soft_force":
            return sample is not None and float(np.max(sample.force_n)) < watch.soft_limit_n
        if self.condition == "paused":
            return self.operator_resumed
        return True  # pressure_following: vented, nothing to tell; the resumed run tries again
