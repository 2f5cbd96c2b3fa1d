"""Deadline pacing of a fixed-rate loop, with jitter and missed-deadline statistics.

Step k is due at the absolute deadline t0 + k·dt (time.perf_counter), so errors never accumulate
the way `sleep(dt)` after each step would. Waiting sleeps (or polls the command pipe) until
`spin_s` before the deadline, then spins: the OS wakes a sleeper up to ~1 ms late, a spin is
exact. Jitter of step k is its start time minus its deadline (>= 0). A deadline is missed when
the previous step's work ran past it (the step cannot start on time however we wait); if the
loop falls more than `max_behind` periods behind, the schedule re-anchors at now instead of
running a burst of late steps.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

JITTER_WINDOW = 4096


class DeadlinePacer:
    """Paces steps at dt_s; `wait(poll)` returns when the next step is due.

    poll(timeout_s) -> None is called instead of sleeping, so the caller can service commands
    (and an emergency stop) while waiting; it must return within timeout_s or earlier.
    """

    def __init__(self, dt_s: float, *, spin_s: float = 0.0005, max_behind: int = 10) -> None:
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        self.dt_s = dt_s
        self.spin_s = spin_s
        self.max_behind = max_behind
        self.t0_s = time.perf_counter()
        self.start_s = self.t0_s
        self.k = 0
        self.missed = 0
        self.steps = 0
        self._jitter_s = np.zeros(JITTER_WINDOW)
        self._n_jitter = 0

    def wait(self, poll: Callable[[float], None]) -> None:
        """Wait for the deadline of the next step, then record its jitter."""
        self.k += 1
        deadline = self.t0_s + self.k * self.dt_s
        now = time.perf_counter()
        if now > deadline:
            self.missed += 1
            if now - deadline > self.max_behind * self.dt_s:
                self.t0_s = now - self.k * self.dt_s
                deadline = now
        while (remaining := deadline - time.perf_counter()) > self.spin_s:
            poll(remaining - self.spin_s)
        while time.perf_counter() < deadline:
            pass
        self._record(time.perf_counter() - deadline)
        self.steps += 1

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
        }
