"""Parameter validation names the field; the SDC factorisation is exact."""

from __future__ import annotations

import numpy as np
import pytest

from controller.model.params import BellowParams, SdreWeights
from controller.model.sdc import derivative, input_matrix, jacobian_matrix, state_matrix


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass_kg": 0.0}, "mass_kg"),
        ({"mass_kg": -1.0}, "mass_kg"),
        ({"damping_n_s_per_m": -0.1}, "damping_n_s_per_m"),
        ({"pressure_lag_s": float("nan")}, "pressure_lag_s"),
        ({"pressure_min_pa": 2e5}, "pressure_min_pa"),
        ({"travel_max_m": -5e-3}, "travel_min_m"),
    ],
)
def test_bellow_params_name_the_bad_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        BellowParams(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"Q": np.eye(3)}, r"Q: expected shape \(2, 2\), found \(3, 3\)"),
        ({"R": np.array([[0.0]])}, "R must be positive definite"),
        ({"R": np.array([[-1e-9]])}, "R must be positive definite"),
        ({"Q": np.array([[1.0, 2.0], [0.0, 1.0]])}, "Q must be symmetric"),
        ({"Q": np.diag([-1.0, 1.0])}, "Q must be positive semi-definite"),
        ({"F_T": np.ones((1, 2))}, "F_T: expected shape"),
        ({"horizon": "forever"}, "horizon must be one of"),
    ],
)
def test_weights_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SdreWeights(**kwargs)


def test_terminal_weight_defaults_to_five_q():
    w = SdreWeights()
    np.testing.assert_array_equal(w.terminal, 5 * w.Q)


def test_sdc_factorisation_reproduces_the_nonlinear_dynamics():
    p = BellowParams()
    rng = np.random.default_rng(0)
    X = np.column_stack(
        [rng.uniform(-2e-3, 31e-3, 5), rng.normal(0, 0.05, 5), rng.uniform(-8e4, 1.5e5, 5)]
    )
    u = rng.uniform(-8e4, 1.5e5, 5)
    F = rng.uniform(0, 2, 5)
    A = state_matrix(p, X[:, 0])
    sdc = (A @ X[:, :, None])[:, :, 0] + input_matrix(p)[:, 0] * u[:, None]
    sdc[:, 1] -= F / p.mass_kg
    # The independent form: m ẍ = A_b p − c v − (k0 x + k2 x³) − F written out longhand.
    acc = (
        p.area_m2 * X[:, 2]
        - p.damping_n_s_per_m * X[:, 1]
        - p.stiffness_n_per_m * X[:, 0]
        - p.hardening_n_per_m3 * X[:, 0] ** 3
        - F
    ) / p.mass_kg
    np.testing.assert_allclose(sdc[:, 1], acc, rtol=1e-12)
    np.testing.assert_allclose(derivative(p, X, u, F), sdc, rtol=1e-12)


def test_jacobian_matches_finite_differences():
    p = BellowParams()
    X = np.array([[12e-3, 0.01, 4e4]])
    J = jacobian_matrix(p, X[:, 0])[0]
    h = np.array([1e-7, 1e-5, 1.0])
    for j in range(3):
        dX = np.zeros(3)
        dX[j] = h[j]
        fd = (
            derivative(p, X + dX, np.zeros(1), np.zeros(1))
            - derivative(p, X - dX, np.zeros(1), np.zeros(1))
        )[0] / (2 * h[j])
        np.testing.assert_allclose(J[:, j], fd, rtol=1e-6, atol=1e-9)
