"""Deadline pacing of a fixed-rate loop, with jitter and missed-deadline statistics: the one
clock of a real-time run.

Each step is due at an absolute deadline, the previous deadline plus dt (time.perf_counter), so
errors never accumulate the way `sleep(dt)` after each step would. Waiting calls `poll` (which
services a serial line, the worker's commands and its emergency-stop channel) until `spin_s`
before the deadline, then spins: the OS wakes a sleeper up to ~1 ms late, a spin is exact.
Jitter of a step is its start time minus its deadline (>= 0). A deadline is missed when the
previous step's work ran past it (the step cannot start on time however we wait); if the loop
falls more than `max_behind` periods behind, the schedule re-anchors at now instead of running a
burst of late steps: that is a stall (the process was stopped, starved or swapped out), kept as a
`Stall` with how late the step was and how many deadlines went by, for the caller to report.

Who uses it: the service's worker paces every real-time run with one (SerialRig then runs with
`external_clock=True` and only services its line in `advance`); a SerialRig used on its own
(`antrum simulate --rig serial`, scripts) paces its `advance` with its own instance.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

JITTER_WINDOW = 4096

#: poll(timeout_s) is called instead of sleeping; it must return within timeout_s (or earlier).
#: A true return value ends the wait at once (an emergency stop or a stop ended the run).
Poll = Callable[[float], bool | None]


@dataclass(frozen=True)
class Stall:
    """The loop fell behind past re-anchoring: the step due at deadline_s (perf_counter) began
    late_s later, and missed_steps = ⌊late_s / dt⌋ deadlines went by without a step."""

    deadline_s: float
    late_s: float
    missed_steps: int


def sleep_poll(timeout_s: float) -> None:
    """A poll with nothing to service: sleep."""
    time.sleep(timeout_s)


class DeadlinePacer:
    """Paces steps at dt_s; `wait(poll)` returns when the next step is due (True), or False
    when poll asked to stop waiting."""

    def __init__(self, dt_s: float, *, spin_s: float = 0.0005, max_behind: int = 10) -> None:
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        self.dt_s = dt_s
        self.spin_s = spin_s
        self.max_behind = max_behind
        self.start_s = time.perf_counter()
        self.deadline_s = self.start_s
        self.missed = 0
        self.steps = 0
        self.stalls = 0
        self.stalled_steps = 0
        self._stall: Stall | None = None
        self._jitter_s = np.zeros(JITTER_WINDOW)
        self._n_jitter = 0

    def wait(self, poll: Poll, dt_s: float | None = None) -> bool:
        """Wait for the next deadline (the last one plus dt_s, default the pacer's), then record
        its jitter. dt_s = 0 services the line once and re-anchors nothing."""
        dt = self.dt_s if dt_s is None else dt_s
        deadline = self.deadline_s + dt
        now = time.perf_counter()
        if now > deadline and dt > 0:
            self.missed += 1
            if now - deadline > self.max_behind * dt:
                late = now - deadline
                # a hair of slack: 0.49 s late at 10 ms is 49 periods, not 48.9999...
                self._stall = Stall(deadline, late, math.floor(late / dt + 1e-9))
                self.stalls += 1
                self.stalled_steps += self._stall.missed_steps
                deadline = now
        self.deadline_s = deadline
        while (remaining := deadline - time.perf_counter()) > self.spin_s:
            if poll(remaining - self.spin_s):
                return False
        while time.perf_counter() < deadline:
            pass
        self._record(time.perf_counter() - deadline)
        self.steps += 1
        return True

    def take_stall(self) -> Stall | None:
        """The stall the last wait found (once), else None."""
        stall, self._stall = self._stall, None
        return stall

    def restart(self) -> None:
        """The next deadline counts from now (after a pause in which nobody waited)."""
        self.deadline_s = time.perf_counter()

    def _record(self, jitter_s: float) -> None:
        self._jitter_s[self._n_jitter % JITTER_WINDOW] = jitter_s
        self._n_jitter += 1

    def stats(self) -> dict[str, float | int]:
        """achieved_rate_hz since start, jitter p99/max (ms) over the last steps, missed count."""
        elapsed = time.perf_counter() - self.start_s
        n = min(self._n_jitter, JITTER_WINDOW)
        window = self._jitter_s[:n]
        return {
            "achieved_rate_hz": self.steps / elapsed if elapsed > 0 else 0.0,
            "jitter_p99_ms": float(np.percentile(window, 99)) * 1e3 if n else 0.0,
            "jitter_max_ms": float(window.max()) * 1e3 if n else 0.0,
            "missed_deadlines": self.missed,
            "paced_steps": self.steps,
            "stalls": self.stalls,
            "stalled_steps": self.stalled_steps,
        }
