"""The grid lookup shared by the discrete model, P(τ) and the Kalman gain gives exactly the
plain formula of its docstring: clamped index and fraction, a two-index gather, a blend."""

from __future__ import annotations

import numpy as np
import pytest

from controller.laws.grid_table import GridTable


def plain(table: np.ndarray, lo: float, step: float, x: np.ndarray) -> np.ndarray:
    pos = (x - lo) / step
    i = np.clip(pos.astype(np.int64), 0, table.shape[1] - 2)
    s = np.clip(pos - i, 0.0, 1.0)[:, None]
    b = np.zeros(x.size, dtype=np.int64) if table.shape[0] == 1 else np.arange(x.size)
    return table[b, i] * (1.0 - s) + table[b, i + 1] * s


@pytest.mark.parametrize("models", [1, 5])
def test_rows_are_the_plain_interpolation_bit_for_bit(models: int) -> None:
    rng = np.random.default_rng(3)
    lo, step = -8e-3, 44.2e-3 / 400
    table = rng.standard_normal((models, 401, 15))
    grid = GridTable(lo, step, table)
    for _ in range(200):
        x = rng.uniform(-15e-3, 45e-3, 5)  # inside, below and beyond the grid
        np.testing.assert_array_equal(grid.rows(x), plain(table, lo, step, x))
    on_points = lo + step * np.array([0, 1, 200, 399, 400])
    np.testing.assert_array_equal(grid.rows(on_points), plain(table, lo, step, on_points))


def test_a_nan_displacement_gives_nan_rows_and_shapes_are_checked() -> None:
    grid = GridTable(0.0, 1.0, np.ones((5, 4, 2)))
    with np.errstate(invalid="ignore"):
        rows = grid.rows(np.array([np.nan, 0.5, 1.0, 2.0, 3.0]))
    assert np.isnan(rows[0]).all() and (rows[1:] == 1.0).all()
    with pytest.raises(ValueError, match="6 bellows"):
        grid.rows(np.zeros(6))
    with pytest.raises(ValueError, match="table"):
        GridTable(0.0, 1.0, np.ones((4, 2)))
