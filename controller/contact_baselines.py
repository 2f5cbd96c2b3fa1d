"""The three baselines the three-phase model is ranked against (model.md §3, step 5).

On the same loading data: linear a δ + b; power law a δ^b (nonlinear least squares in force,
started from the log-space fit, because a log-space fit weights the small forces far too much);
and the continuous piecewise-linear model with the three-phase breakpoints (least squares on a
hinge basis). Coefficient layouts: linear (a, b), power law (a, b), piecewise linear
(c0, c1, c2, c3) with F = c0 + c1 δ + c2 (δ − δ1)₊ + c3 (δ − δ2)₊.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from controller.contact import FloatArray

BASELINES = ("linear", "power_law", "piecewise_linear")
_EXP_CAP = 700.0


def power_ols(d: FloatArray, f: FloatArray) -> tuple[float, float]:
    """(ln k, n) of the ordinary least squares `ln F = ln k + n ln δ`; NaN if δ is constant."""
    x = np.log(d)
    if np.ptp(x) == 0.0:
        return math.nan, math.nan
    n, ln_k = np.polyfit(x, np.log(f), 1)
    return float(ln_k), float(n)


def fit_baselines(
    d: FloatArray, f: FloatArray, bounds: tuple[float, float]
) -> dict[str, tuple[float, ...]]:
    """Least-squares coefficients of the three baselines (layout in `ThreePhaseFit`)."""
    lin = np.linalg.lstsq(np.column_stack([d, np.ones_like(d)]), f, rcond=None)[0]
    ln_d = np.log(d)

    def model(q: FloatArray) -> FloatArray:
        return np.exp(np.minimum(q[0] + q[1] * ln_d, _EXP_CAP))

    power = least_squares(
        lambda q: model(q) - f,
        x0=power_ols(d, f),
        jac=lambda q: np.column_stack([model(q), model(q) * ln_d]),
        method="lm",  # MINPACK: far faster than TRF for two parameters and 10k residuals
    ).x
    hinge = np.column_stack(
        [np.ones_like(d), d, np.maximum(d - bounds[0], 0.0), np.maximum(d - bounds[1], 0.0)]
    )
    pwl = np.linalg.lstsq(hinge, f, rcond=None)[0]
    return {
        "linear": (float(lin[0]), float(lin[1])),
        "power_law": (math.exp(float(power[0])), float(power[1])),
        "piecewise_linear": tuple(float(c) for c in pwl),
    }


def baseline_force(
    name: str, c: tuple[float, ...], bounds: tuple[float, float], d: FloatArray
) -> FloatArray:
    """Force (N) of one baseline at δ (m), 0 for δ <= 0."""
    dp = np.maximum(d, 0.0)
    if name == "linear":
        f = c[0] * dp + c[1]
    elif name == "power_law":
        f = c[0] * dp ** c[1]
    else:
        hinges = c[2] * np.maximum(dp - bounds[0], 0.0) + c[3] * np.maximum(dp - bounds[1], 0.0)
        f = c[0] + c[1] * dp + hinges
    return np.where(d > 0.0, f, 0.0)


def r_squared(f: FloatArray, model: FloatArray) -> float:
    """Coefficient of determination 1 − SSE/SST (NaN if F is constant)."""
    sst = float(np.sum((f - f.mean()) ** 2))
    return 1.0 - float(np.sum((f - model) ** 2)) / sst if sst > 0.0 else math.nan
