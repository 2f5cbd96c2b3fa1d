"""Boundary checks shared by the parameter classes: one place, messages that name the field."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


def positive(name: str, value: float) -> None:
    """Raise ValueError unless `value` is a finite number > 0."""
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def non_negative(name: str, value: float) -> None:
    """Raise ValueError unless `value` is a finite number >= 0."""
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def matrix(name: str, value: object, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Return `value` as a float array of exactly `shape`, or raise naming the argument."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every entry must be finite")
    return arr


def symmetric(name: str, value: NDArray[np.float64], *, definite: bool) -> None:
    """Raise unless `value` is symmetric and positive (semi-)definite."""
    if not np.allclose(value, value.T, rtol=1e-10, atol=0.0):
        raise ValueError(f"{name} must be symmetric")
    eig_min = float(np.linalg.eigvalsh(value).min())
    scale = float(np.abs(value).max()) or 1.0
    if definite and eig_min <= 0:
        raise ValueError(f"{name} must be positive definite (smallest eigenvalue {eig_min:.3g})")
    if not definite and eig_min < -1e-12 * scale:
        raise ValueError(
            f"{name} must be positive semi-definite (smallest eigenvalue {eig_min:.3g})"
        )
