"""Identification of a bellow's mechanics (model.md §2), with or without a pressure sensor.

m ẍ + c ẋ + k0 x + k2 x³ = A_b p − F, divided by A_b, is linear in its coefficients:

    p = (m/A_b) ẍ + (c/A_b) ẋ + (k0/A_b) x + (k2/A_b) x³ + (1/A_b) F + p₀

Every signal passes through one zero-phase Gaussian filter h (σ = `smoothing_s`), and x also
through the exact first and second time derivatives of that same kernel, so that ẋ_f = d/dt h∗x
and ẍ_f = d²/dt² h∗x: the filtered signals obey the same linear equation (x³ is filtered as a
signal of its own), the regression stays consistent, and the coefficients come from least
squares. (A Savitzky–Golay derivative is not the derivative of its own smoothed signal; at the
excitation's top tones that biased the damping by 2–3 %.) p₀ lumps the sensor offsets (Pa).
In free space F = 0,
so only the ratios to A_b are fixed; A_b needs contact-force data (the coefficient of F) or the
geometry. m/A_b needs excitation near the mechanical resonance (√(k0/m)/2π ≈ 17 Hz), which the
regulator's lag filters out, so it is usually reported as not identified.

Without a pressure sensor the regulator and the mechanics are fitted together (variable
projection): for a lag τ_p and dead time θ the regulator's response p̃ to the commands (unit
gain) is simulated and regressed as above; (τ_p, θ) minimise the residual. The regulator's gain g
then only appears in the ratios (κ/g), so it is not identified and the profile takes g = 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from controller.identification.common import (
    TRAIN_FRACTION,
    Z_95,
    Estimate,
    estimate,
    newey_west,
    nrmse,
)
from controller.identification.regulator import MAX_DEAD_STEPS, simulate_regulator

FloatArray = NDArray[np.float64]

UNITS = {
    "mass_per_area": "kg/m²",
    "damping_per_area": "Pa·s/m",
    "stiffness_per_area": "Pa/m",
    "hardening_per_area": "Pa/m³",
    "inverse_area": "1/m²",
    "offset_pa": "Pa",
}
#: Contact force above this (95th percentile of |F|, N) makes the F term part of the fit.
CONTACT_FORCE_N = 0.02
#: A term must explain at least this fraction of the pressure's spread to count as identified:
#: the sampling bias is a few Pa whatever the term (m/A_b was −15 % off at a 0.4 % share), so a
#: 2.5 % share keeps it within about 3 %.
MIN_CONTRIBUTION = 0.025


@dataclass(frozen=True)
class MechanicsFit:
    """The coefficients of the divided equation of motion (UNITS), the held-out NRMSE of the
    pressure (or of the regulator's simulated pressure, without a sensor), the filter window,
    and the fitted regulator lag and dead time where there was no pressure sensor."""

    terms: dict[str, Estimate] = field(default_factory=dict)
    nrmse: float = math.nan
    window: int = 0
    lag_s: Estimate | None = None
    dead_time_s: Estimate | None = None


def smoothing_s(dt_s: float) -> float:
    """σ of the Gaussian filter (s): 30 ms, and at least 1.5 periods at low rates."""
    return max(0.03, 1.5 * dt_s)


class GaussianFilter:
    """h∗y and its first two time derivatives for signals sampled every dt_s (zero phase).

    Kernel h(t) = exp(−t²/2σ²)/(σ√(2π)) on ±4σ, h' = −t/σ² h, h'' = (t²/σ⁴ − 1/σ²) h, each
    sampled and multiplied by dt_s (a Riemann sum of the convolution integral)."""

    def __init__(self, dt_s: float) -> None:
        sigma = smoothing_s(dt_s)
        self.half = math.ceil(4 * sigma / dt_s)
        t = np.arange(-self.half, self.half + 1) * dt_s
        h = np.exp(-0.5 * (t / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi)) * dt_s
        self.kernels = (h / h.sum(), -t / sigma**2 * h, (t**2 / sigma**4 - 1 / sigma**2) * h)

    def __call__(self, y: FloatArray, deriv: int = 0) -> FloatArray:
        # (h ∗ y)[n] = Σ_j h(t_j) y[n − j]: np.convolve's own definition, kernel centred.
        return np.convolve(y, self.kernels[deriv], mode="same")


def _regressors(
    flt: GaussianFilter, disp_m: FloatArray, force_n: FloatArray
) -> tuple[list[str], FloatArray]:
    """Names and filtered columns [ẍ, ẋ, x, x³, (F), 1] of the divided equation."""
    names = ["mass_per_area", "damping_per_area", "stiffness_per_area", "hardening_per_area"]
    columns = [flt(disp_m, 2), flt(disp_m, 1), flt(disp_m), flt(disp_m**3)]
    if float(np.percentile(np.abs(force_n), 95)) > CONTACT_FORCE_N:
        names.append("inverse_area")
        columns.append(flt(force_n))
    names.append("offset_pa")
    columns.append(np.ones_like(disp_m))
    return names, np.stack(columns, axis=1)


def _split(n: int, window: int) -> tuple[slice, slice]:
    """Training and held-out rows, leaving out the filter's one-sided ends."""
    edge = window
    n_train = int(TRAIN_FRACTION * (n - 2 * edge))
    return slice(edge, edge + n_train), slice(edge + n_train, n - edge)


def _solve(
    names: list[str], X: FloatArray, target: FloatArray, train: slice, window: int
) -> tuple[FloatArray, dict[str, Estimate]]:
    """Least squares with Newey–West intervals; a term that explains less than
    MIN_CONTRIBUTION of the pressure is not identified however narrow its interval: the
    sampled pressure (held commands put a kink in it every period) biases so small a term far
    more than its interval says (on the twin, m/A_b by −15 % with a ±0.7 % interval)."""
    coef, *_ = np.linalg.lstsq(X[train], target[train], rcond=None)
    cov = newey_west(X[train], target[train] - X[train] @ coef, lags=window)
    half = Z_95 * np.sqrt(np.maximum(np.diag(cov), 0.0))
    scale = float(np.std(target[train]))
    terms = {}
    for i, name in enumerate(names):
        value, ci = float(coef[i]), float(half[i])
        if name == "offset_pa":  # an offset is fixed by the data even when it is near zero
            terms[name] = Estimate(value, ci, UNITS[name])
            continue
        est = estimate(value, ci, UNITS[name])
        share = abs(value) * float(np.std(X[train, i])) / scale if scale > 0 else 0.0
        if est.identified and share < MIN_CONTRIBUTION:
            note = f"its term explains {share:.1%} of the pressure: the excitation hardly sees it"
            est = Estimate(value, ci, UNITS[name], identified=False, note=note)
        terms[name] = est
    return np.asarray(coef, dtype=np.float64), terms


def fit_mechanics(
    dt_s: float, disp_m: FloatArray, pressure_pa: FloatArray, force_n: FloatArray
) -> MechanicsFit:
    """The divided equation of motion of one bellow from measured pressure."""
    flt = GaussianFilter(dt_s)
    names, X = _regressors(flt, disp_m, force_n)
    p = flt(pressure_pa)
    train, held = _split(p.size, flt.half)
    coef, terms = _solve(names, X, p, train, flt.half)
    return MechanicsFit(terms, nrmse(p[held], X[held] @ coef), flt.half)


def fit_without_pressure(
    dt_s: float, command_pa: FloatArray, disp_m: FloatArray, force_n: FloatArray
) -> MechanicsFit:
    """Regulator lag and dead time with the mechanics, from commands and displacement alone
    (module docstring); the coefficients are per unit regulator gain."""
    flt = GaussianFilter(dt_s)
    names, X = _regressors(flt, disp_m, force_n)
    train, held = _split(disp_m.size, flt.half)

    def response(theta: FloatArray) -> FloatArray:
        lag, dead = float(theta[0]), float(theta[1])
        p = simulate_regulator(command_pa, float(command_pa[0]), dt_s, lag, 1.0, 0.0, dead)
        return flt(p)

    def residual(theta: FloatArray) -> FloatArray:
        p = response(theta)
        coef, *_ = np.linalg.lstsq(X[train], p[train], rcond=None)
        return np.asarray(X[train] @ coef - p[train])

    best = None
    for d in range(MAX_DEAD_STEPS + 1):
        lower, upper = [1e-3, d * dt_s], [5.0, (d + 1) * dt_s]
        start = np.array([0.2, (d + 0.5) * dt_s])
        sol = least_squares(residual, start, bounds=(lower, upper), x_scale=[0.05, dt_s])
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    p = response(best.x)
    coef, terms = _solve(names, X, p, train, flt.half)
    half = Z_95 * np.sqrt(np.maximum(np.diag(newey_west(best.jac, best.fun, flt.half)), 0.0))
    return MechanicsFit(
        terms,
        nrmse(p[held], X[held] @ coef),
        flt.half,
        lag_s=estimate(float(best.x[0]), float(half[0]), "s"),
        dead_time_s=Estimate(float(best.x[1]), float(half[1]), "s"),
    )
