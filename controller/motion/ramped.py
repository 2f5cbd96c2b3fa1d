"""A raised-cosine wave whose stroke and frequency change linearly over a time D (the fed
state's decay over a meal's gastric residence).

On the wave's own clock τ, with A₀ → A₁ and f₀ → f₁ over [0, D] and constant after:

    A(τ) = A₀ + (A₁ − A₀) min(τ, D)/D
    θ(τ) = 2π [f₀ τ + ½ (f₁ − f₀) τ²/D]               for τ ≤ D
         = θ(D) + 2π f₁ (τ − D)                        for τ > D
    x_d,i = ½ s_i A(τ) (1 − cos(θ(τ) − φ_i))           once θ(τ) > φ_i, 0 before

with s_i the bellow's amplitude scale. Its derivatives (ω = dθ/dτ = 2π f(τ), ω' = 2π(f₁−f₀)/D,
A' = (A₁−A₀)/D inside the ramp, both 0 after):

    ẋ_d,i = ½ s_i [A' (1 − cos ψ) + A ω sin ψ],   ψ = θ − φ_i
    ẍ_d,i = ½ s_i [2 A' ω sin ψ + A (ω' sin ψ + ω² cos ψ)]

With A₁ = A₀ and f₁ = f₀ it is `Trajectory`'s wave.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from controller.motion.trajectory import (
    MAX_FREQUENCY_HZ,
    MAX_STROKE_M,
    N_BELLOWS,
    FloatArray,
)


def _ones() -> tuple[float, ...]:
    return (1.0,) * N_BELLOWS


def _zeros() -> tuple[float, ...]:
    return (0.0,) * N_BELLOWS


@dataclass(frozen=True)
class RampedWave:
    """Stroke amplitude_m → end_amplitude_m (m) and frequency_hz → end_frequency_hz (Hz) over
    ramp_s (s) of the wave's clock; per-bellow scale and phase lag as Trajectory's."""

    amplitude_m: float
    end_amplitude_m: float
    frequency_hz: float
    end_frequency_hz: float
    ramp_s: float
    amplitude_scale: tuple[float, ...] = field(default_factory=_ones)
    phase_rad: tuple[float, ...] = field(default_factory=_zeros)
    name: str = "ramped"
    kind: Literal["ramped_cosine"] = "ramped_cosine"

    def __post_init__(self) -> None:
        for name in ("amplitude_m", "end_amplitude_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= MAX_STROKE_M):
                raise ValueError(f"{name} must be in (0, {MAX_STROKE_M:g}] m, got {value!r}")
        for name in ("frequency_hz", "end_frequency_hz"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= MAX_FREQUENCY_HZ):
                raise ValueError(f"{name} must be in (0, {MAX_FREQUENCY_HZ:g}] Hz, got {value!r}")
        if not (math.isfinite(self.ramp_s) and self.ramp_s > 0):
            raise ValueError(f"ramp_s must be > 0, got {self.ramp_s!r}")
        peak = max(self.amplitude_m, self.end_amplitude_m) * max(self.amplitude_scale)
        if peak > MAX_STROKE_M * (1 + 1e-12):
            raise ValueError(
                f"amplitude_scale makes a stroke of {peak * 1e3:.2f} mm, beyond the "
                f"{MAX_STROKE_M * 1e3} mm travel"
            )

    @property
    def period_s(self) -> float:
        """The period at the start, 1/f₀ (s)."""
        return 1.0 / self.frequency_hz

    @property
    def start_s(self) -> tuple[float, ...]:
        """When each bellow leaves rest, θ(τ) = φ_i (s)."""
        return tuple(self._clock_of_phase(phase) for phase in self.phase_rad)

    @property
    def max_speed_m_s(self) -> float:
        """An upper bound of |ẋ_d|: ½ max A · (2π max f + |A'|/max A · 2)."""
        a_max = max(self.amplitude_m, self.end_amplitude_m) * max(self.amplitude_scale)
        slope = abs(self.end_amplitude_m - self.amplitude_m) / self.ramp_s
        omega = 2 * math.pi * max(self.frequency_hz, self.end_frequency_hz)
        return 0.5 * (a_max * omega + 2 * slope * max(self.amplitude_scale))

    @cached_property
    def _scale(self) -> FloatArray:
        return np.asarray(self.amplitude_scale, dtype=float)

    @cached_property
    def _phase(self) -> FloatArray:
        return np.asarray(self.phase_rad, dtype=float)

    def _clock(self, tau: FloatArray) -> tuple[FloatArray, ...]:
        """A, A', θ, ω, ω' at clock times τ (each of τ's shape)."""
        d = self.ramp_s
        a0, a1, f0, f1 = (
            self.amplitude_m,
            self.end_amplitude_m,
            self.frequency_hz,
            self.end_frequency_hz,
        )
        inside = tau < d
        s = np.clip(tau, 0.0, d)
        amplitude = a0 + (a1 - a0) * s / d
        slope = np.where(inside, (a1 - a0) / d, 0.0)
        theta_in = 2 * math.pi * (f0 * s + 0.5 * (f1 - f0) * s * s / d)
        theta = theta_in + 2 * math.pi * f1 * np.maximum(tau - d, 0.0)
        omega = 2 * math.pi * (f0 + (f1 - f0) * s / d)
        omega_dot = np.where(inside, 2 * math.pi * (f1 - f0) / d, 0.0)
        return amplitude, slope, theta, omega, omega_dot

    def motion(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """x_d (m), ẋ_d (m/s), ẍ_d (m/s²) at clock time(s) t_s (module docstring)."""
        tau = np.asarray(t_s, dtype=float)
        amplitude, slope, theta, omega, omega_dot = (c[..., None] for c in self._clock(tau))
        psi = theta - self._phase
        running = (psi > 0.0) & (tau[..., None] > 0.0)
        half = 0.5 * self._scale
        sin_psi, cos_psi = np.sin(psi), np.cos(psi)
        x = half * amplitude * (1.0 - cos_psi)
        v = half * (slope * (1.0 - cos_psi) + amplitude * omega * sin_psi)
        acc = half * (
            2 * slope * omega * sin_psi + amplitude * (omega_dot * sin_psi + omega**2 * cos_psi)
        )
        zero = 0.0
        return np.where(running, x, zero), np.where(running, v, zero), np.where(running, acc, zero)

    def reference(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray]:
        x, v, _ = self.motion(t_s)
        return x, v

    def _clock_of_phase(self, theta: float) -> float:
        """The clock time τ at which θ(τ) = theta (rad, ≥ 0)."""
        d, f0, f1 = self.ramp_s, self.frequency_hz, self.end_frequency_hz
        theta_d = 2 * math.pi * (f0 * d + 0.5 * (f1 - f0) * d)
        if theta >= theta_d:
            return d + (theta - theta_d) / (2 * math.pi * f1)
        k = (f1 - f0) / d  # θ/2π = f₀ τ + ½ k τ²
        turns = theta / (2 * math.pi)
        if abs(k) < 1e-15:
            return turns / f0
        return (-f0 + math.sqrt(f0 * f0 + 2 * k * turns)) / k

    def clock_at(self, disp_m: float, *, rising: bool) -> float:
        """The clock time at which bellow 0 is at disp_m on the first cycle (its stroke there
        taken as A₀'s; the switch's blend takes what that leaves)."""
        amplitude = self.amplitude_m * self.amplitude_scale[0]
        fraction = min(max(disp_m / amplitude, 0.0), 1.0)
        psi = math.acos(1.0 - 2.0 * fraction)
        if not rising:
            psi = 2.0 * math.pi - psi
        return self._clock_of_phase(psi + self.phase_rad[0])

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "amplitude_m": self.amplitude_m,
            "end_amplitude_m": self.end_amplitude_m,
            "frequency_hz": self.frequency_hz,
            "end_frequency_hz": self.end_frequency_hz,
            "ramp_s": self.ramp_s,
            "amplitude_scale": list(self.amplitude_scale),
            "phase_rad": list(self.phase_rad),
            "name": self.name,
        }
