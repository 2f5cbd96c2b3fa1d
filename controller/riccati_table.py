"""P(τ) of the receding horizon tabulated over the displacement (model.md §5).

With a fixed time to go, the frozen problem at a control instant depends on the state only
through A(X), and A(X) only through the spring entry −k(x)/m. So P(τ_r; x) is one smooth function
of x: it is evaluated once by the batched closed form at grid points over the travel (and a
margin) and interpolated linearly per step, which the tests hold within 1e-5 of the largest
entry of a direct solve. The cycle and run horizons change τ every step and are solved directly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from controller.discrete_model import GRID_MARGIN_M, GRID_POINTS
from controller.ftsdre import FiniteHorizonProblem, StableBasis
from controller.params import BellowParams
from controller.sdc import state_matrix

FloatArray = NDArray[np.float64]


class RiccatiTable:
    """P(τ; x) at a fixed τ for the design bellow, interpolated at any displacements."""

    def __init__(self, params: BellowParams, problem: FiniteHorizonProblem, tau_s: float) -> None:
        lo = params.travel_min_m - GRID_MARGIN_M
        hi = params.travel_max_m + GRID_MARGIN_M
        self.grid_m = np.linspace(lo, hi, GRID_POINTS)
        self._lo, self._step = lo, (hi - lo) / (GRID_POINTS - 1)
        basis = StableBasis(state_matrix(params, self.grid_m), problem.E, problem.V)
        P = problem.riccati(basis, np.full(GRID_POINTS, tau_s))
        self._table = P.reshape(GRID_POINTS, 9)
        self._last = GRID_POINTS - 2

    def at(self, disp_m: FloatArray) -> FloatArray:
        """P (n, 3, 3) at each displacement of disp_m (n,), clamped to the grid."""
        pos = (disp_m - self._lo) / self._step
        i = np.clip(pos.astype(np.int64), 0, self._last)
        frac = np.clip(pos - i, 0.0, 1.0)[:, None]
        rows = self._table[i] * (1.0 - frac) + self._table[i + 1] * frac
        return rows.reshape(-1, 3, 3)
