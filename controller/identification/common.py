"""What every identification fit shares: an estimate with its interval, the interval's
covariance, and the held-out score (controller.identification.regulator,
controller.identification.mechanics).

Intervals use a Newey–West covariance: residuals of filtered or simulated signals are correlated
over several samples, and the plain least-squares covariance would be too narrow. A quantity whose
95 % interval is wider than ±MAX_RELATIVE_CI of its value is reported as not identified; a fit is
scored on the part of the record it was not fitted on (TRAIN_FRACTION splits it) as
NRMSE = RMS(error)/(max − min) of the measured signal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

TRAIN_FRACTION = 0.7
#: Fewest control steps an identification takes (10 s at 100 Hz; 60 s at 100 Hz is best).
MIN_IDENTIFY_STEPS = 1000
MAX_RELATIVE_CI = 0.10
Z_95 = 1.959963984540054


@dataclass(frozen=True)
class Estimate:
    """One identified quantity: value, 95 % half-width (same unit), whether the data fix it,
    and why not when they do not."""

    value: float
    ci95: float
    unit: str
    identified: bool = True
    note: str = ""

    def to_dict(self) -> dict[str, float | str | bool]:
        return {
            "value": self.value,
            "ci95": self.ci95,
            "unit": self.unit,
            "identified": self.identified,
            "note": self.note,
        }


def estimate(value: float, half: float, unit: str) -> Estimate:
    """An estimate, identified when its 95 % interval is within ±MAX_RELATIVE_CI of it."""
    ok = math.isfinite(half) and value != 0 and abs(half) <= MAX_RELATIVE_CI * abs(value)
    note = "" if ok else f"95 % interval wider than ±{MAX_RELATIVE_CI:.0%} of the value"
    return Estimate(float(value), float(half), unit, identified=bool(ok), note=note)


def newey_west(X: FloatArray, residual: FloatArray, lags: int) -> FloatArray:
    """Heteroscedasticity- and autocorrelation-consistent covariance of least-squares
    coefficients (Bartlett weights over `lags`), from regressors (or a Jacobian) X (n, k)."""
    n = X.shape[0]
    XtX_inv = np.linalg.inv(X.T @ X)
    Xe = X * residual[:, None]
    S = Xe.T @ Xe
    for lag in range(1, lags + 1):
        w = 1.0 - lag / (lags + 1.0)
        G = Xe[lag:].T @ Xe[:-lag]
        S += w * (G + G.T)
    return np.asarray(XtX_inv @ S @ XtX_inv * n / max(n - X.shape[1], 1))


def nrmse(measured: FloatArray, predicted: FloatArray) -> float:
    """RMS(predicted − measured) / (max − min of measured); NaN for a flat record."""
    span = float(np.ptp(measured))
    return float(np.sqrt(np.mean((predicted - measured) ** 2)) / span) if span > 0 else math.nan
