"""Identification of a bellow's pressure regulator from its commands and measured pressure.

Model (model.md §2 with what a real regulator adds): ṗ = (g u(t − θ) + b − p)/τ_p, gain g,
offset b (Pa), dead time θ = d T + δ (0 ≤ δ < T). With the command held over each period the
exact sampled form is

    p_{k+1} = a p_k + β₁ u_{k−d} + β₂ u_{k−d−1} + (1 − a) b,       a = e^{−T/τ_p}
    β₁ = g (1 − e^{−(T−δ)/τ_p}),   β₂ = g (e^{−(T−δ)/τ_p} − a)

It is fitted by output error: the model runs free from the commands alone and (τ_p, g, b, θ) are
chosen by nonlinear least squares against the measured pressure, for each whole dead time d and
δ inside the period. A one-step regression on p_k would be quicker but is biased by the sensor
noise in its regressor (at 100 Hz a ≈ 0.96, and 200 Pa of noise pulls τ_p down by about 5 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.signal import lfilter

from controller.identification.common import (
    TRAIN_FRACTION,
    Z_95,
    Estimate,
    estimate,
    newey_west,
    nrmse,
)

FloatArray = NDArray[np.float64]

MAX_DEAD_STEPS = 5


@dataclass(frozen=True)
class RegulatorFit:
    """τ_p (s), gain g, offset b (Pa), dead time θ (s), and the held-out NRMSE of p."""

    lag_s: Estimate
    gain: Estimate
    offset_pa: Estimate
    dead_time_s: Estimate
    nrmse: float

    def simulate(self, u_pa: FloatArray, p0_pa: float, dt_s: float) -> FloatArray:
        """p_k from the commands u_k (held) and p_0, with the fitted model."""
        theta = (self.lag_s.value, self.gain.value, self.offset_pa.value, self.dead_time_s.value)
        return simulate_regulator(u_pa, p0_pa, dt_s, *theta)


def simulate_regulator(
    u_pa: FloatArray,
    p0_pa: float,
    dt_s: float,
    lag_s: float,
    gain: float,
    offset_pa: float,
    dead_time_s: float,
) -> FloatArray:
    """The exact sampled regulator of the module docstring, run free from p_0 (before the
    record the command is taken as its first value)."""
    a = math.exp(-dt_s / lag_s)
    d = int(dead_time_s // dt_s + 1e-9)
    frac = min(max(dead_time_s - d * dt_s, 0.0), dt_s)
    e = math.exp(-(dt_s - frac) / lag_s)
    b1, b2 = gain * (1 - e), gain * (e - a)
    u = np.concatenate([np.full(d + 1, u_pa[0]), u_pa])[: u_pa.size + 1]
    drive = b1 * u[1:] + b2 * u[:-1] + (1 - a) * offset_pa  # drive[k] acts from k to k + 1
    # y_k = a y_{k−1} + drive_{k−1}, y_0 = p_0 (lfilter's state before the first sample).
    out, _ = lfilter([0.0, 1.0], [1.0, -a], drive, zi=[p0_pa])
    return np.asarray(out)


def first_guess(u_pa: FloatArray, p_pa: FloatArray, dt_s: float) -> tuple[float, float, float]:
    """(τ_p, g, b) of the one-step regression p_{k+1} = a p_k + β u_k + γ: a starting point."""
    X = np.stack([p_pa[:-1], u_pa[:-1], np.ones(p_pa.size - 1)], axis=1)
    (a, beta, gamma), *_ = np.linalg.lstsq(X, p_pa[1:], rcond=None)
    a = min(max(float(a), 1e-6), 1 - 1e-9)
    return -dt_s / math.log(a), float(beta) / (1 - a), float(gamma) / (1 - a)


def fit_regulator(u_pa: FloatArray, p_pa: FloatArray, dt_s: float) -> RegulatorFit:
    """The regulator of one bellow (module docstring), fitted on the record's first part and
    scored on the rest."""
    n_train = int(TRAIN_FRACTION * u_pa.size)
    u, p = u_pa[:n_train], p_pa[:n_train]
    lag0, gain0, offset0 = first_guess(u, p, dt_s)

    def residual(theta: FloatArray) -> FloatArray:
        return simulate_regulator(u, float(p[0]), dt_s, *theta) - p

    best = None
    for d in range(MAX_DEAD_STEPS + 1):
        start = np.array([min(max(lag0, 2e-3), 9.0), gain0, offset0, (d + 0.5) * dt_s])
        lower = [1e-3, 0.05, -1e5, d * dt_s]
        upper = [10.0, 20.0, 1e5, (d + 1) * dt_s]
        start = np.clip(start, lower, upper)
        sol = least_squares(residual, start, bounds=(lower, upper), x_scale=[0.05, 0.1, 500, dt_s])
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    half = Z_95 * np.sqrt(np.maximum(np.diag(newey_west(best.jac, best.fun, lags=4)), 0.0))
    lag, gain, offset, dead = (float(v) for v in best.x)
    held = slice(n_train, None)
    predicted = simulate_regulator(u_pa[held], float(p_pa[held][0]), dt_s, lag, gain, offset, dead)
    return RegulatorFit(
        lag_s=estimate(lag, float(half[0]), "s"),
        gain=estimate(gain, float(half[1]), ""),
        offset_pa=Estimate(offset, float(half[2]), "Pa"),
        dead_time_s=Estimate(dead, float(half[3]), "s"),
        nrmse=nrmse(p_pa[held], predicted),
    )
