"""The sampled bellow model: exact at equilibria, the ZOH of the true Jacobian, a faithful table,
and one-step predictions against a stiff integration of the nonlinear model."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from controller.model.discrete_model import PlantArrays, ZohTable, tangent_force_n, tangent_zoh
from controller.model.params import BellowParams
from controller.model.sdc import derivative, input_matrix, jacobian_matrix

B = BellowParams(travel_max_m=31.2e-3)
PLANT = PlantArrays.of(B)


def _step(X: np.ndarray, u: float, force: float, h: float) -> np.ndarray:
    Phi, G_u, G_f = tangent_zoh(PLANT, X[0], h)
    f = tangent_force_n(PLANT, np.asarray(X[0]), np.asarray(force))
    return Phi @ X + G_u * u + G_f * f


@pytest.mark.parametrize("x0", [0.0, 8e-3, 20.8e-3, 31e-3])
def test_phi_is_the_zoh_of_the_true_jacobian(x0: float) -> None:
    h = 1 / 18
    Phi, G_u, _ = tangent_zoh(PLANT, x0, h)
    J = jacobian_matrix(B, np.array([x0]))[0]
    aug = np.zeros((4, 4))
    aug[:3, :3], aug[:3, 3:] = J, input_matrix(B)
    E = scipy.linalg.expm(aug * h)
    np.testing.assert_allclose(Phi, E[:3, :3], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(G_u, E[:3, 3], rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize(("x0", "force"), [(5e-3, 0.0), (18e-3, 0.3), (30e-3, 0.05)])
def test_an_equilibrium_is_a_fixed_point(x0: float, force: float) -> None:
    p = (B.stiffness_at(np.array(x0)) * x0 + force) / B.area_m2
    X = np.array([x0, 0.0, float(p)])
    np.testing.assert_allclose(_step(X, float(p), force, 1 / 18), X, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("rate_hz", [18.0, 100.0])
def test_one_step_prediction_against_the_nonlinear_model(rate_hz: float) -> None:
    """From a state moving as on the paper's wave (6 mm/s, the pressure 2 kPa short of the
    command), the re-linearised step tracks a stiff integration of the nonlinear model."""
    h = 1 / rate_hz
    x0, force = 10e-3, 0.1
    p0 = float((B.stiffness_at(np.array(x0)) * x0 + force) / B.area_m2)
    X0 = np.array([x0, 6e-3, p0])
    u = p0 + 2e3

    def rhs(_t: float, X: np.ndarray) -> np.ndarray:
        return derivative(B, X[None, :], np.array([u]), np.array([force]))[0]

    exact = solve_ivp(rhs, (0, h), X0, method="Radau", rtol=1e-11, atol=1e-14).y[:, -1]
    predicted = _step(X0, u, force, h)
    moved = abs(exact[0] - X0[0])
    assert abs(predicted[0] - exact[0]) < 0.02 * moved
    assert abs(predicted[2] - exact[2]) < 1e-9 * abs(exact[2])  # the pressure lag is linear


@pytest.mark.parametrize("h", [1 / 18, 1 / 100, 0.013])
def test_table_interpolates_within_its_stated_accuracy(h: float) -> None:
    table = ZohTable((B,), h)
    x = np.random.default_rng(0).uniform(B.travel_min_m, B.travel_max_m, 300)
    got = table.at(x)
    want = tangent_zoh(PLANT, x, h)
    for a, b in zip(got, want, strict=True):
        assert np.abs(a - b).max() <= 2e-4 * np.abs(b).max()
