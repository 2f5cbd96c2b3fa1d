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

from controller.laws.ftsdre import FiniteHorizonProblem, StableBasis
from controller.laws.grid_table import GridTable
from controller.model.discrete_model import GRID_MARGIN_M, GRID_POINTS, plant_arrays
from controller.model.params import BellowParams
from controller.model.sdc import state_matrix

FloatArray = NDArray[np.float64]


class RiccatiTable:
    """P(τ; x) at a fixed τ, per bellow model, interpolated at any displacements.

    models: one BellowParams for every bellow or one per bellow, with `problem` batched over
    them (controller.laws.design.design_problem).
    """

    def __init__(
        self, models: tuple[BellowParams, ...], problem: FiniteHorizonProblem, tau_s: float
    ) -> None:
        lo = models[0].travel_min_m - GRID_MARGIN_M
        hi = models[0].travel_max_m + GRID_MARGIN_M
        self.grid_m = np.linspace(lo, hi, GRID_POINTS)
        self._lo, self._step = lo, (hi - lo) / (GRID_POINTS - 1)
        A = state_matrix(plant_arrays(models), self.grid_m[:, None])  # (points, models, 3, 3)
        basis = StableBasis(A, problem.E, problem.V)
        P = problem.riccati(basis, np.full((GRID_POINTS, len(models)), tau_s))
        table = P.reshape(GRID_POINTS, len(models), 9)
        self._table = GridTable(lo, self._step, np.swapaxes(table, 0, 1))  # (models, points, 9)

    def at(self, disp_m: FloatArray) -> FloatArray:
        """P (n, 3, 3) at each displacement of disp_m (n,), bellow i with model i (or the one
        model), clamped to the grid."""
        return self._table.rows(disp_m).reshape(-1, 3, 3)
