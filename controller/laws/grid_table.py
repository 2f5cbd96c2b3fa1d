"""Rows of numbers tabulated per bellow model over one uniform displacement grid.

The discrete model (Φ, Γ_u, Γ_f), the receding-horizon P(τ) and the Kalman gain all depend on
the state only through a displacement x₀, so each is tabulated at grid points x_j = lo + j·step
for every model and interpolated linearly at each control step:

    j = clamp(⌊(x − lo)/step⌋, 0, points − 2),   s = clamp((x − lo)/step − j, 0, 1)
    row(x) = row_j (1 − s) + row_{j+1} s

Every step evaluates three of these tables for all five bellows, so the lookup is written for
speed: the table is kept flat, (models · points, width), and bellow i reads model i (or the one
model) with one `take` on the first axis, instead of a two-index fancy gather; the clamps are
np.maximum / np.minimum (np.clip costs several times more on five numbers). The values are
exactly those of the plain formula.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class GridTable:
    """table (models, points, width) over the grid lo + j·step (m); rows(x) (n, width).

    With one model every bellow reads it; with several, bellow i reads model i (n at most the
    number of models). The table is never modified (it may be shared between controllers).
    """

    def __init__(self, lo_m: float, step_m: float, table: FloatArray) -> None:
        if table.ndim != 3 or table.shape[1] < 2:
            raise ValueError(f"table: expected (models, points >= 2, width), found {table.shape}")
        self.n_models, self.n_points, self.width = table.shape
        self._lo, self._step = lo_m, step_m
        self._last = self.n_points - 2
        self._flat = np.ascontiguousarray(table).reshape(-1, self.width)
        self._flat.flags.writeable = False
        self._bases: dict[int, IntArray] = {}

    def index(self, disp_m: FloatArray) -> tuple[IntArray, FloatArray]:
        """Row j of each bellow's model in the flat table, and s (n, 1), for x = disp_m (n,)."""
        # Clamping the position to [0, points − 1] first clamps j and s as above, in one pass.
        pos = np.minimum(np.maximum((disp_m - self._lo) / self._step, 0.0), self._last + 1.0)
        i = np.minimum(pos.astype(np.int64), self._last)
        frac = (pos - i)[:, None]
        return i + self._model_base(disp_m.shape[0]), frac

    def rows(self, disp_m: FloatArray) -> FloatArray:
        """The interpolated rows (n, width) at the displacements disp_m (n,) (m)."""
        row, frac = self.index(disp_m)
        return self.blend(row, frac)

    def blend(self, row: IntArray, frac: FloatArray) -> FloatArray:
        """row_j (1 − s) + row_{j+1} s for flat rows j and fractions s from `index`."""
        flat = self._flat
        # mode="clip": a NaN displacement (a diverged estimate) gives NaN rows, not an IndexError.
        after = flat.take(row + 1, axis=0, mode="clip")
        return flat.take(row, axis=0, mode="clip") * (1.0 - frac) + after * frac

    def _model_base(self, n: int) -> IntArray:
        """The first flat row of each bellow's model: 0 for one model, i · points else."""
        base = self._bases.get(n)
        if base is None:
            if self.n_models > 1 and n > self.n_models:
                raise ValueError(f"{n} bellows read a table of {self.n_models} models")
            many = self.n_models > 1
            base = np.arange(n, dtype=np.int64) * self.n_points if many else np.zeros(1, np.int64)
            self._bases[n] = base
        return base
