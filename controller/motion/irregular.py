"""Irregular contractions (MMC phase II): single raised-cosine contractions at random times.

Contraction j starts at c_j on the wave's clock and lasts T (a motility period, 20 s); bellow i
follows it φ_i T / 2π later:

    x_d,i(τ) = ½ a_j (1 − cos(2π (τ − c_j − l_i)/T))   for 0 ≤ τ − c_j − l_i < T, l_i = φ_i T/2π

and is at rest between contractions. The starts are a renewal process: c_{j+1} − c_j = T + E_j
with E_j exponential of mean 60/r − T, so contractions never overlap and come r per minute on
average (r below 60/T: phase II is slower than phase III's 3 per minute); the first comes E_0
after the clock starts. Amplitudes a_j are uniform in [a_min, a_max]. Everything is drawn from
numpy's PCG64 with the step's seed, so the same seed gives the same contractions on every
machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from controller.motion.trajectory import MAX_STROKE_M, MOTILITY_FREQUENCY_HZ, N_BELLOWS, FloatArray

#: One contraction's duration (s): a 3-per-minute wave's period.
CONTRACTION_S = 1.0 / MOTILITY_FREQUENCY_HZ


def _zeros() -> tuple[float, ...]:
    return (0.0,) * N_BELLOWS


@dataclass(frozen=True)
class IrregularWave:
    """rate_per_min contractions a minute on average, each of amplitude in [amplitude_min_m,
    amplitude_max_m] (m) and duration contraction_s (s), drawn from seed, over span_s (s)."""

    rate_per_min: float
    amplitude_min_m: float
    amplitude_max_m: float
    span_s: float
    seed: int = 0
    contraction_s: float = CONTRACTION_S
    phase_rad: tuple[float, ...] = field(default_factory=_zeros)
    name: str = "irregular"
    kind: Literal["irregular"] = "irregular"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.contraction_s) and self.contraction_s > 0):
            raise ValueError(f"contraction_s must be > 0, got {self.contraction_s!r}")
        fastest = 60.0 / self.contraction_s
        if not (math.isfinite(self.rate_per_min) and 0 < self.rate_per_min < fastest):
            raise ValueError(
                f"rate_per_min must be in (0, {fastest:g}) (contractions of {self.contraction_s:g}"
                f" s cannot come faster without overlapping), got {self.rate_per_min!r}"
            )
        if not (0 < self.amplitude_min_m <= self.amplitude_max_m <= MAX_STROKE_M):
            raise ValueError(
                f"need 0 < amplitude_min_m <= amplitude_max_m <= {MAX_STROKE_M:g} m, got "
                f"{self.amplitude_min_m!r}, {self.amplitude_max_m!r}"
            )
        if not (math.isfinite(self.span_s) and self.span_s > 0):
            raise ValueError(f"span_s must be > 0, got {self.span_s!r}")

    @cached_property
    def contractions(self) -> tuple[FloatArray, FloatArray]:
        """(starts c_j (s), amplitudes a_j (m)) of every contraction that starts within span_s."""
        rng = np.random.default_rng(self.seed)
        mean_gap_s = 60.0 / self.rate_per_min - self.contraction_s
        starts: list[float] = []
        t = float(rng.exponential(mean_gap_s))
        while t < self.span_s:
            starts.append(t)
            t += self.contraction_s + float(rng.exponential(mean_gap_s))
        amplitudes = rng.uniform(self.amplitude_min_m, self.amplitude_max_m, len(starts))
        return np.asarray(starts, dtype=float), np.asarray(amplitudes, dtype=float)

    @cached_property
    def _lag_s(self) -> FloatArray:
        return np.asarray(self.phase_rad, dtype=float) * self.contraction_s / (2 * math.pi)

    @property
    def period_s(self) -> float:
        """The mean interval between contractions, 60/r (s)."""
        return 60.0 / self.rate_per_min

    @property
    def frequency_hz(self) -> float:
        return self.rate_per_min / 60.0

    @property
    def start_s(self) -> tuple[float, ...]:
        return tuple(float(lag) for lag in self._lag_s)

    @property
    def max_speed_m_s(self) -> float:
        return 0.5 * self.amplitude_max_m * 2 * math.pi / self.contraction_s

    def motion(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """x_d (m), ẋ_d (m/s), ẍ_d (m/s²) at clock time(s) t_s (module docstring)."""
        starts, amplitudes = self.contractions
        tau = np.asarray(t_s, dtype=float)[..., None] - self._lag_s  # (..., 5)
        if starts.size == 0:
            zero = np.zeros(tau.shape)
            return zero, zero.copy(), zero.copy()
        j = np.searchsorted(starts, tau, side="right") - 1
        jj = np.maximum(j, 0)
        local = tau - starts[jj]
        running = (j >= 0) & (local < self.contraction_s)
        omega = 2 * math.pi / self.contraction_s
        half = 0.5 * amplitudes[jj]
        phase = omega * local
        x = np.where(running, half * (1.0 - np.cos(phase)), 0.0)
        v = np.where(running, half * omega * np.sin(phase), 0.0)
        acc = np.where(running, half * omega**2 * np.cos(phase), 0.0)
        return x, v, acc

    def reference(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray]:
        x, v, _ = self.motion(t_s)
        return x, v

    def clock_at(self, disp_m: float, *, rising: bool) -> float:
        """A switch into the wave starts its clock (at rest until the first contraction)."""
        return 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "rate_per_min": self.rate_per_min,
            "amplitude_min_m": self.amplitude_min_m,
            "amplitude_max_m": self.amplitude_max_m,
            "span_s": self.span_s,
            "seed": self.seed,
            "contraction_s": self.contraction_s,
            "phase_rad": list(self.phase_rad),
            "name": self.name,
        }
