"""The observer: its Riccati solution against scipy, offsets learned to the value the physics
gives, and the delay predictor against a brute-force integration of the nonlinear model."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from controller.laws.observer import (
    DelayedObserver,
    ObserverTuning,
    augmented,
    filter_riccati,
    noise_covariances,
)
from controller.model.discrete_model import PlantArrays, tangent_zoh
from controller.model.params import BellowParams
from controller.model.sdc import derivative

B = BellowParams(travel_max_m=31.2e-3)


@pytest.mark.parametrize("pressure", [True, False])
@pytest.mark.parametrize("rate_hz", [18.0, 100.0])
def test_doubling_solution_equals_scipy(pressure: bool, rate_hz: float) -> None:
    grid = np.linspace(B.travel_min_m, B.travel_max_m, 7)
    F, H = augmented(*tangent_zoh(PlantArrays.of(B), grid, 1 / rate_hz), pressure)
    Q, R = noise_covariances(ObserverTuning(), pressure)
    P = filter_riccati(F, H, Q, R)
    for i in range(grid.size):
        ref = scipy.linalg.solve_discrete_are(F[i].T, H.T, Q, R)
        # Diagonal entries to 1e-5 of their own size (the velocity, 1e-8 m²/s² against pressures
        # of 1e4 Pa², is the least well scaled for scipy); the residual below is the real check.
        np.testing.assert_allclose(np.diag(P[i]), np.diag(ref), rtol=1e-5)
        residual = F[i] @ P[i] @ F[i].T + Q - P[i]
        gain_term = F[i] @ P[i] @ H.T @ np.linalg.solve(H @ P[i] @ H.T + R, H @ P[i] @ F[i].T)
        assert np.abs(residual - gain_term).max() <= 1e-9 * np.abs(P[i]).max()


def _truth(commands: np.ndarray, dt_s: float, area_factor: float, force_n: float, times):
    """X at each of `times` (s) from a stiff integration of the nonlinear model (area scaled)
    under the piecewise-constant commands, one solve per period."""
    plant = BellowParams(travel_max_m=31.2e-3, area_m2=B.area_m2 * area_factor)
    times = np.asarray(times, dtype=float)
    out = np.zeros((times.size, 3))
    X = np.zeros(3)
    for k, u in enumerate(commands):

        def rhs(_t: float, Y: np.ndarray, u: float = u) -> np.ndarray:
            return derivative(plant, Y[None, :], np.array([u]), np.array([force_n]))[0]

        lo, hi = k * dt_s, (k + 1) * dt_s
        inside = (times > lo) & (times <= hi)
        t_eval = np.unique(np.append(times[inside], hi))
        sol = solve_ivp(rhs, (lo, hi), X, method="LSODA", rtol=1e-10, atol=1e-13, t_eval=t_eval)
        for j in np.flatnonzero(inside):
            out[j] = sol.y[:, np.searchsorted(sol.t, times[j])]
        X = sol.y[:, -1]
    return out


@pytest.mark.parametrize("delay_periods", [0.0, 1.0, 2.0, 0.4, 1.7])
def test_predictor_reaches_the_true_present_state(delay_periods: float) -> None:
    """Readings D old, commands sent each period: `now()` matches the brute-force X(t_k)."""
    dt = 1 / 18
    n_steps = 160
    rng = np.random.default_rng(1)
    base = 3e4 + 1.5e4 * np.sin(2 * np.pi * 0.1 * dt * np.arange(n_steps))
    commands = base + rng.normal(0, 2e3, n_steps)
    k = np.arange(n_steps)
    read = _truth(commands, dt, 1.0, 0.0, k * dt - delay_periods * dt)
    present = _truth(commands, dt, 1.0, 0.0, k * dt)
    obs = DelayedObserver((B,), dt, 1, measured_pressure=True, delay_s=delay_periods * dt)
    errors = []
    for j in k:
        obs.update(read[j, :1], read[j, 2:], np.zeros(1))
        errors.append(abs(obs.now()[0, 0] - present[j, 0]))
        obs.sent(commands[j : j + 1])
    settled = np.array(errors[60:])
    assert settled.max() < 15e-6  # against a motion of about 0.3 mm per period


@pytest.mark.parametrize("pressure", [True, False])
def test_a_wrong_area_is_learned_as_the_force_it_misses(pressure: bool) -> None:
    """A bellow 20 % larger than designed: at rest d_F = (A_design − A_true) p, x̂ = x."""
    dt = 1 / 18
    commands = np.full(200, 4e4)
    k = np.arange(201)
    X = _truth(commands, dt, 1.2, 0.05, k * dt)
    obs = DelayedObserver((B,), dt, 1, measured_pressure=pressure)
    for j in range(200):
        obs.update(X[j, :1], X[j, 2:] if pressure else None, np.array([0.05]))
        obs.sent(commands[j : j + 1])
    xi = obs.now()[0]
    assert xi[0] == pytest.approx(X[199, 0], abs=2e-6)
    if pressure:
        assert xi[3] == pytest.approx((B.area_m2 - 1.2 * B.area_m2) * X[199, 2], rel=0.02)
