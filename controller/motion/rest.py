"""The ring at rest: x_d = ẋ_d = ẍ_d = 0 for every bellow (a protocol's hold, phase I).

A switch into rest from a moving wave keeps the reference continuous: DesiredMotion blends the
jump out with a half-cosine of duration π·|δ| / v, v being this wave's `max_speed_m_s`, the
speed a relaxing bellow is allowed (half of it at most during the blend).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from controller.motion.trajectory import (
    MOTILITY_FREQUENCY_HZ,
    N_BELLOWS,
    SYMMETRIC_STROKE_M,
    FloatArray,
)

#: How fast a bellow may relax into a hold (m/s): the fasting wave's own peak speed,
#: ½ · 20.8 mm · 2π · 0.05 Hz ≈ 3.3 mm/s.
RELAX_SPEED_M_S = 0.5 * SYMMETRIC_STROKE_M * 2 * np.pi * MOTILITY_FREQUENCY_HZ


@dataclass(frozen=True)
class Rest:
    """No motion. period_s is nominal (the metrics' window needs one): a motility period."""

    relax_speed_m_s: float = RELAX_SPEED_M_S
    name: str = "rest"
    kind: Literal["rest"] = "rest"

    @property
    def period_s(self) -> float:
        return 1.0 / MOTILITY_FREQUENCY_HZ

    @property
    def frequency_hz(self) -> float:
        return MOTILITY_FREQUENCY_HZ

    @property
    def start_s(self) -> tuple[float, ...]:
        return (0.0,) * N_BELLOWS

    @property
    def max_speed_m_s(self) -> float:
        return self.relax_speed_m_s

    def motion(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Zeros shaped as Trajectory.motion: (5,) for a scalar, t.shape + (5,) else."""
        shape = (N_BELLOWS,) if isinstance(t_s, float) else (*np.shape(t_s), N_BELLOWS)
        zero = np.zeros(shape)
        return zero, zero.copy(), zero.copy()

    def reference(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray]:
        x, v, _ = self.motion(t_s)
        return x, v

    def clock_at(self, disp_m: float, *, rising: bool) -> float:
        return 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "relax_speed_m_s": self.relax_speed_m_s, "name": self.name}
