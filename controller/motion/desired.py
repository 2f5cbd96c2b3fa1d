"""The desired motion x_d of a run: its trajectory, and live switches that never step it.

A switch at run time t_s picks the new wave's clock origin t₀ so that bellow 0 continues from
where it is in the same direction of travel (½A'(1 − cos θ') = x_d now). The other bellows, with
their own lags and strokes, would still jump by δ_i = x_old,i(t_s) − x_new,i(t_s); that jump is
blended out with a half-cosine over a time D:

    x_d,i(t) = x_new,i(t − t₀) + δ_i h((t − t_s)/D),   h(s) = ½ (1 + cos π s) on [0, 1], 0 after

h has zero slope at both ends, and D = max(D_min, π max|δ| / v_new) with v_new the new wave's
largest speed, so the blend never moves a bellow faster than half the new wave does: x_d stays
continuous in position (its velocity changes to the new wave's) and its largest step per period
is at most 1.5 times the new wave's own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller.laws.reference import ReferencePoint
from controller.motion.trajectory import Wave

FloatArray = NDArray[np.float64]

#: Shortest blend of a switch (s).
MIN_BLEND_S = 1.0


@dataclass(frozen=True)
class _Blend:
    jump_m: FloatArray  # δ_i at the switch
    start_s: float
    duration_s: float

    def offsets(self, t_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        s = (t_s - self.start_s) / self.duration_s
        if s >= 1.0:
            zero = np.zeros_like(self.jump_m)
            return zero, zero, zero
        s = max(s, 0.0)
        w = math.pi / self.duration_s
        h = 0.5 * (1.0 + math.cos(math.pi * s))
        dh = -0.5 * w * math.sin(math.pi * s)
        ddh = -0.5 * w * w * math.cos(math.pi * s)
        return self.jump_m * h, self.jump_m * dh, self.jump_m * ddh


class DesiredMotion:
    """x_d, ẋ_d, ẍ_d of every bellow at run time t, through live trajectory switches."""

    def __init__(self, trajectory: Wave) -> None:
        self.trajectory = trajectory
        #: Run time at which the current trajectory's clock reads zero.
        self.origin_s = 0.0
        self._blend: _Blend | None = None
        # The last point asked for: a control step asks for t + T, the next one for (k + 1) T,
        # the same float seven times in ten, so the wave is evaluated once for both.
        self._last: tuple[float, ReferencePoint] | None = None

    def at(self, t_s: float) -> ReferencePoint:
        if self._last is not None and self._last[0] == t_s:
            return self._last[1]
        x, v, a = self.trajectory.motion(t_s - self.origin_s)
        point = ReferencePoint(x, v, a)
        if self._blend is not None:
            point = point.shifted(self._blend.offsets(t_s))
        self._last = (t_s, point)
        return point

    def switch(self, trajectory: Wave, t_s: float) -> None:
        """Continue with `trajectory` from run time t_s without a jump (module docstring)."""
        now = self.at(t_s)
        clock_s = trajectory.clock_at(float(now.disp_m[0]), rising=float(now.vel_m_s[0]) >= 0.0)
        self._continue(trajectory, clock_s, t_s, now)

    def resume(
        self, trajectory: Wave, clock_s: float, t_s: float, from_disp_m: FloatArray | None = None
    ) -> None:
        """Continue with `trajectory` at its clock time clock_s from run time t_s (a resumed
        suspension: the start of the cycle it was in), the jump blended out as a switch's is:
        from where the rig is (from_disp_m, at rest: a vented rig relaxed wherever it went),
        or from where x_d is."""
        now = self.at(t_s) if from_disp_m is None else ReferencePoint.at_rest(from_disp_m)
        self._continue(trajectory, clock_s, t_s, now)

    def _continue(self, trajectory: Wave, clock_s: float, t_s: float, now: ReferencePoint) -> None:
        self._last = None
        self.trajectory = trajectory
        self.origin_s = t_s - clock_s
        x_new, _, _ = trajectory.motion(t_s - self.origin_s)
        jump = now.disp_m - x_new
        largest = float(np.abs(jump).max())
        if largest == 0.0:
            self._blend = None
            return
        duration = max(MIN_BLEND_S, math.pi * largest / trajectory.max_speed_m_s)
        self._blend = _Blend(jump, t_s, duration)
