"""Coulomb friction with stiction on the bellow tips (the seal and guide of each chamber).

Karnopp's model, resolved per integrator substep h:

    at rest (|ẋ| ≤ v_s) and |F_net| ≤ F_s   → stuck: x held, ẋ = 0
    at rest and |F_net| > F_s               → breaks away: friction −F_c sign(F_net)
    sliding (|ẋ| > v_s)                     → friction −F_c sign(ẋ)

where F_net = A_b p − k0 x − c ẋ − k2 x³ − F is every other force on the tip (N) and F_c ≤ F_s.
Friction can stop a sliding tip within a substep but never reverse it: a tip whose velocity
changes sign over a substep ends it at rest, so the next substep decides stick or slip. Without
that rule the held friction of a 1 ms substep would chatter the velocity around zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class Friction:
    """coulomb_n: kinetic F_c (N); stiction_n: breakaway F_s (N); rest_speed_m_s: v_s (m/s)."""

    coulomb_n: float = 0.0
    stiction_n: float = 0.0
    rest_speed_m_s: float = 1e-5

    def __post_init__(self) -> None:
        if self.coulomb_n < 0:
            raise ValueError(f"coulomb_n must be >= 0, got {self.coulomb_n}")
        if self.stiction_n < self.coulomb_n:
            raise ValueError(
                f"stiction_n ({self.stiction_n}) must be >= coulomb_n ({self.coulomb_n})"
            )
        if self.rest_speed_m_s <= 0:
            raise ValueError(f"rest_speed_m_s must be > 0, got {self.rest_speed_m_s}")

    @property
    def enabled(self) -> bool:
        return self.stiction_n > 0

    def force(self, vel_m_s: FloatArray, net_n: FloatArray) -> tuple[FloatArray, BoolArray]:
        """(friction force opposing the motion, as a force pushing the tip OUTWARD (N), stuck).

        The returned force adds to the contact-force column (which is subtracted in m ẍ).
        """
        sliding = np.abs(vel_m_s) > self.rest_speed_m_s
        stuck = ~sliding & (np.abs(net_n) <= self.stiction_n)
        direction = np.where(sliding, np.sign(vel_m_s), np.sign(net_n))
        return np.where(stuck, 0.0, self.coulomb_n * direction), stuck

    @staticmethod
    def settle(
        disp_m: FloatArray,
        vel_m_s: FloatArray,
        disp_before_m: FloatArray,
        vel_before_m_s: FloatArray,
        stuck: BoolArray,
    ) -> None:
        """After a substep, in place: stuck tips back where they were at rest; tips whose
        velocity changed sign (friction stopped them) at rest where they are."""
        reversed_ = vel_before_m_s * vel_m_s < 0.0
        disp_m[stuck] = disp_before_m[stuck]
        vel_m_s[stuck | reversed_] = 0.0
