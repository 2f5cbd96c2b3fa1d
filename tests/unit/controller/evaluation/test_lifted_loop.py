"""The lifted loop of the pre-run check, against references built here from model.md: the
plant's block is the exponential of its continuous Jacobian (scipy), the paper law's filters
are the equations of §5, a variation scales the parameters it names, and the horizon visits
the times to go it should."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from controller.evaluation.lifted_loop import LinearisedLoop, PlantVariation, horizon_taus
from controller.laws.design import ControllerConfig
from controller.laws.horizon import Horizon
from controller.model.discrete_model import PlantArrays
from controller.model.params import BellowParams

BELLOW = BellowParams(travel_max_m=31.2e-3)


def plant_zoh(b: BellowParams, x0_m: float, dt_s: float) -> np.ndarray:
    """Φ = expm(J T) of m ẍ + c ẋ + (k0 + k2 x²) x = A p, ṗ = (u − p)/τ_p at rest at x0."""
    k_t = b.stiffness_n_per_m + 3 * b.hardening_n_per_m3 * x0_m**2
    m = b.mass_kg
    J = np.array(
        [
            [0.0, 1.0, 0.0],
            [-k_t / m, -b.damping_n_s_per_m / m, b.area_m2 / m],
            [0.0, 0.0, -1.0 / b.pressure_lag_s],
        ]
    )
    return np.asarray(scipy.linalg.expm(J * dt_s))


@pytest.mark.parametrize("measured", [True, False])
@pytest.mark.parametrize("x0_m", [2e-3, 18e-3, 30e-3])
def test_the_open_paper_loop_is_the_plant_and_the_laws_filters(measured: bool, x0_m: float):
    """With the gains zeroed (u = 0) the paper loop's lifted state [x, v, p | x_prev, v̂, p_model
    | u] steps as: the plant by Φ; x_prev takes the reading; v̂ = α v̂ + (1 − α)(x − x_prev)/T
    with α = e^(−T/τ_v); p_model = a · (p read, or the model's own) with a = e^(−T/τ_p); u = 0."""
    config = ControllerConfig(bellow=BELLOW, law="paper", use_measured_pressure=measured)
    loop = LinearisedLoop(config, np.array([x0_m]))
    loop.gains = np.zeros_like(loop.gains)
    maps = loop.maps([PlantVariation()], true_delay_s=0.0)
    T = config.dt_s
    alpha = math.exp(-T / config.velocity_filter_s)
    a = math.exp(-T / BELLOW.pressure_lag_s)
    expected = np.zeros((7, 7))
    expected[:3, :3] = plant_zoh(BELLOW, x0_m, T)
    expected[3, 0] = 1.0
    expected[4, 0], expected[4, 3], expected[4, 4] = (1 - alpha) / T, -(1 - alpha) / T, alpha
    if measured:
        expected[5, 2] = a
    else:
        expected[5, 5] = a
    assert maps.shape[1:] == (1, 7, 7)
    for step_map in maps[:, 0]:
        np.testing.assert_allclose(
            step_map, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max()
        )


def test_a_true_delay_holds_the_readings_in_flight():
    """With n periods of true delay the law acts on the reading of n periods ago: the lifted
    state carries n (x, p) pairs, and with the gains zeroed they only shift along the line."""
    config = ControllerConfig(bellow=BELLOW, law="paper")
    loop = LinearisedLoop(config, np.array([10e-3]))
    loop.gains = np.zeros_like(loop.gains)
    n = 3
    M = loop.maps([PlantVariation()], true_delay_s=n * config.dt_s)[0, 0]
    assert M.shape == (3 + 2 * n + 4, 3 + 2 * n + 4)
    np.testing.assert_array_equal(M[3:5, [0, 2]], np.eye(2))  # the newest pair is read now
    for k in range(1, n):  # each older pair is the one before it
        np.testing.assert_array_equal(M[3 + 2 * k : 5 + 2 * k, 1 + 2 * k : 3 + 2 * k], np.eye(2))


def test_a_variation_scales_what_it_names():
    design = PlantArrays.of(BELLOW)
    varied = PlantVariation(stiffness=1.3, damping=0.7, area=1.1, lag=2.0).apply(design)
    assert varied.stiffness_n_per_m == pytest.approx(1.3 * BELLOW.stiffness_n_per_m)
    assert varied.hardening_n_per_m3 == pytest.approx(1.3 * BELLOW.hardening_n_per_m3)
    assert varied.damping_n_s_per_m == pytest.approx(0.7 * BELLOW.damping_n_s_per_m)
    assert varied.area_m2 == pytest.approx(1.1 * BELLOW.area_m2)
    assert varied.pressure_lag_s == pytest.approx(2.0 * BELLOW.pressure_lag_s)
    assert varied.mass_kg == pytest.approx(BELLOW.mass_kg)


def test_a_varied_plant_changes_the_plant_block_only():
    config = ControllerConfig(bellow=BELLOW, law="paper")
    loop = LinearisedLoop(config, np.array([10e-3]))
    loop.gains = np.zeros_like(loop.gains)
    stiff = BellowParams(
        travel_max_m=31.2e-3,
        stiffness_n_per_m=1.5 * BELLOW.stiffness_n_per_m,
        hardening_n_per_m3=1.5 * BELLOW.hardening_n_per_m3,
    )
    M = loop.maps([PlantVariation(), PlantVariation(stiffness=1.5)], true_delay_s=0.0)[0]
    np.testing.assert_allclose(M[1, :3, :3], plant_zoh(stiff, 10e-3, config.dt_s), rtol=1e-9)
    np.testing.assert_array_equal(M[0, 3:], M[1, 3:])


@pytest.mark.parametrize(
    ("horizon", "expected"),
    [
        (Horizon("receding", dt_s=0.1, receding_s=1.5), [1.5]),
        (Horizon("cycle", dt_s=0.25, period_s=1.0), [1.0, 0.75, 0.5, 0.25]),
        (Horizon("run", dt_s=0.5, run_duration_s=2.0), [2.0, 1.5, 1.0, 0.5]),
    ],
)
def test_the_horizon_visits_each_time_to_go_once(horizon: Horizon, expected: list[float]):
    np.testing.assert_allclose(horizon_taus(horizon), expected)


def test_a_long_run_is_cut_to_its_last_window():
    taus = horizon_taus(Horizon("run", dt_s=1.0, run_duration_s=600.0), max_window_s=10.0)
    np.testing.assert_allclose(taus, np.arange(10.0, 0.0, -1.0))
