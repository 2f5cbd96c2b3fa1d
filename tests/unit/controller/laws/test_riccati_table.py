"""The tabulated receding-horizon P(τ; x) against a direct closed-form solve."""

from __future__ import annotations

import numpy as np
import pytest

from controller.laws.design import ControllerConfig, design_problem
from controller.laws.ftsdre import StableBasis
from controller.laws.riccati_table import RiccatiTable
from controller.model.sdc import state_matrix


@pytest.mark.parametrize("law", ["offset-free", "paper"])
def test_table_equals_the_direct_solve(law: str) -> None:
    config = ControllerConfig(law=law)
    problem = design_problem(config)
    table = RiccatiTable((config.bellow,), problem, config.weights.receding_horizon_s)
    b = config.bellow  # the grid covers the travel and GRID_MARGIN_M beyond both ends
    x = np.random.default_rng(3).uniform(b.travel_min_m - 4e-3, b.travel_max_m + 4e-3, 200)
    basis = StableBasis(state_matrix(config.bellow, x), problem.E, problem.V)
    direct = problem.riccati(basis, np.full(x.size, config.weights.receding_horizon_s))
    got = table.at(x)
    for i in range(3):
        for j in range(3):
            scale = np.abs(direct[:, i, j]).max()
            assert np.abs(got[:, i, j] - direct[:, i, j]).max() <= 1e-5 * scale, (i, j)
