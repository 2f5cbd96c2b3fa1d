"""The admittance law of many runs at once, each with its own fixed gains (a study's points).

Per bellow b, with the gains of the point it belongs to, the same exact ZOH as
`controller.laws.admittance.AdmittanceFilter` (the force read now held over the period that ends
now):

    s_k = Φ_b s_{k−1} + Γ_b u_k,   u_k = −(F_k − F_d,b)₊ (or without the dead zone)

and the offsets x_r − x_d = e, ė, ë now and one period ahead. A point with admittance off adds
nothing (its filter still runs, as a single run's does). Gains never change during a study
point, so there are no ramps or fades here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from controller.laws.admittance import (
    AdmittanceGains,
    virtual_acceleration,
    zoh_matrices,
    zoh_step,
)

FloatArray = NDArray[np.float64]


class AdmittanceBank:
    """gains[j], enabled[j]: point j's law; each point owns `per_point` consecutive bellows.

    The batch twin of `controller.laws.admittance.AdmittanceFilter`, on the same operations
    (`zoh_matrices`, `zoh_step`, `virtual_acceleration`); the filter keeps the live run's gain
    ramps and on/off fades, which a study's fixed points never need (AdmittanceFilter's
    docstring). One test holds them equal, bit for bit:
    tests/unit/loop/test_batch_loop.py::test_batched_points_equal_their_single_runs_bit_for_bit.
    """

    def __init__(
        self,
        gains: list[AdmittanceGains],
        enabled: list[bool],
        dt_s: float,
        per_point: int = 5,
    ) -> None:
        for g, on in zip(gains, enabled, strict=True):
            if on:  # a law that is off (a study's baseline) never reaches x_r
                g.validate_for_rate(1.0 / dt_s)
        maps = {g: zoh_matrices(g, dt_s) for g in set(gains)}
        rep = lambda values: np.repeat(np.asarray(values, dtype=float), per_point)  # noqa: E731
        self._Phi = np.repeat(np.stack([maps[g][0] for g in gains]), per_point, axis=0)
        self._Gamma = np.repeat(np.stack([maps[g][1] for g in gains]), per_point, axis=0)
        self._setpoint = rep([g.force_setpoint_n for g in gains])
        self._dead_zone = np.repeat(np.array([g.dead_zone for g in gains]), per_point)
        self._mass = rep([g.mass_kg for g in gains])
        self._damping = rep([g.damping_n_s_per_m for g in gains])
        self._stiffness = rep([g.stiffness_n_per_m for g in gains])
        self._weight = rep([1.0 if on else 0.0 for on in enabled])
        n = len(gains) * per_point
        self._state = np.zeros((n, 2))
        self._input = np.zeros(n)

    def advance(self, force_n: FloatArray) -> None:
        """Move every state to now with the forces just read (N, (n,))."""
        excess = force_n - self._setpoint
        excess = np.where(self._dead_zone, np.maximum(excess, 0.0), excess)
        self._input = -excess
        self._state = self._next(self._state)

    def _next(self, state: FloatArray) -> FloatArray:
        return zoh_step(state, self._Phi, self._Gamma, self._input)

    def _offsets(self, state: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        acc = virtual_acceleration(self._input, state, self._mass, self._damping, self._stiffness)
        w = self._weight
        return w * state[:, 0], w * state[:, 1], w * acc

    def offsets(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """What each law adds to x_d, ẋ_d, ẍ_d now (m, m/s, m/s²)."""
        return self._offsets(self._state)

    def offsets_next(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The same one period ahead, with the forces held."""
        return self._offsets(self._next(self._state))
