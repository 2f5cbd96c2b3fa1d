"""The identification wave (mode `identify`): a multisine reference that excites each bellow
over its stroke in free space, with its band chosen from the model's time constants.

Bellow i follows, from rest,

    x_d,i(t) = w(t) [c + Σ_j a sin(2π f_j t + φ_ij)],   w(t) = ½(1 − cos(π t / t_r)) for t < t_r

with f_j = h_j f_0 harmonics of the base frequency f_0 (so the wave repeats every 1/f_0 and a
record of whole periods has no leakage), log-spaced from f_0 up to f_max. f_max is four times the
regulator's corner 1/(2π τ_p) (the pressure cannot follow much beyond it, and the mechanics'
resonance √(k0/m)/2π ≈ 17 Hz is far above it), and at most a quarter of the control rate. The
phases φ_ij are Schroeder's (crest factor about 1.6) plus a different random offset per bellow, so
the five records are independent; the amplitude a is set so that the wave spans 10 % … 90 % of
the symmetric stroke, inside the travel and far below the pressure limits. The ramp w lets every
bellow leave rest smoothly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.model.params import BellowParams
from controller.motion.trajectory import N_BELLOWS, SYMMETRIC_STROKE_M

FloatArray = NDArray[np.float64]

N_TONES = 14
RAMP_S = 3.0


def default_band(params: BellowParams, rate_hz: float) -> tuple[float, float]:
    """(f_0, f_max) in Hz for the design bellow at a control rate (module docstring)."""
    corner_hz = 1.0 / (2 * math.pi * params.pressure_lag_s)
    return 0.05, min(4.0 * corner_hz, 0.25 * rate_hz)


@dataclass(frozen=True)
class Multisine:
    """The identification wave. base_hz: f_0; max_hz: highest tone; seed: phases; the wave spans
    [low_m, high_m] (m) of each bellow's stroke."""

    base_hz: float = 0.05
    max_hz: float = 3.2
    low_m: float = 0.1 * SYMMETRIC_STROKE_M
    high_m: float = 0.9 * SYMMETRIC_STROKE_M
    seed: int = 0
    name: str = field(default="identify")
    kind: Literal["multisine"] = "multisine"

    def __post_init__(self) -> None:
        if not (0 < self.base_hz < self.max_hz and math.isfinite(self.max_hz)):
            raise ValueError(
                f"need 0 < base_hz < max_hz, got base_hz {self.base_hz}, max_hz {self.max_hz}"
            )
        if not (0 <= self.low_m < self.high_m <= SYMMETRIC_STROKE_M * 1.5):
            raise ValueError(f"need 0 <= low_m < high_m, got {self.low_m}, {self.high_m}")
        if self.kind != "multisine":
            raise ValueError(f"kind must be 'multisine', got {self.kind!r}")

    @property
    def period_s(self) -> float:
        return 1.0 / self.base_hz

    @property
    def frequency_hz(self) -> float:
        """The wave's repetition rate (the metrics discard one period of it)."""
        return self.base_hz

    @property
    def start_s(self) -> tuple[float, ...]:
        return (0.0,) * N_BELLOWS

    @cached_property
    def harmonics(self) -> NDArray[np.int64]:
        """The tones as multiples of f_0: log-spaced, distinct."""
        top = max(1, int(self.max_hz / self.base_hz))
        raw = np.unique(np.round(np.geomspace(1, top, N_TONES)).astype(np.int64))
        return raw

    @cached_property
    def _phases(self) -> FloatArray:
        k = np.arange(1, self.harmonics.size + 1)
        schroeder = -np.pi * k * (k - 1) / self.harmonics.size
        offsets = np.random.default_rng(self.seed).uniform(0, 2 * np.pi, (N_BELLOWS, 1))
        return np.asarray(schroeder[None, :] + offsets * self.harmonics[None, :])

    @cached_property
    def _scale(self) -> tuple[float, float]:
        """(centre c, amplitude a) so that one period spans exactly [low_m, high_m]."""
        t = np.linspace(0.0, self.period_s, 20_000, endpoint=False)
        raw = self._raw(t)[0]
        lo, hi = float(raw.min()), float(raw.max())
        a = (self.high_m - self.low_m) / (hi - lo)
        return self.low_m - a * lo, a

    def _raw(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Σ sin, its first and second time derivatives for unit amplitude: t.shape + (5,)."""
        w = 2 * np.pi * self.base_hz * self.harmonics  # (tones,)
        arg = t[..., None, None] * w + self._phases  # (..., 5, tones)
        s, c = np.sin(arg), np.cos(arg)
        return s.sum(-1), (c * w).sum(-1), (-s * w * w).sum(-1)

    def motion(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """x_d (m), ẋ_d (m/s), ẍ_d (m/s²) at time(s) t_s, shaped as Trajectory.motion."""
        t = np.asarray(t_s, dtype=float)
        centre, a = self._scale
        s, ds, dds = self._raw(t)
        y, dy, ddy = centre + a * s, a * ds, a * dds
        tt = np.clip(t, 0.0, RAMP_S)[..., None]
        ramping = (t < RAMP_S)[..., None]
        w = np.where(ramping, 0.5 * (1 - np.cos(np.pi * tt / RAMP_S)), 1.0)
        dw = np.where(ramping, 0.5 * np.pi / RAMP_S * np.sin(np.pi * tt / RAMP_S), 0.0)
        ddw = np.where(ramping, 0.5 * (np.pi / RAMP_S) ** 2 * np.cos(np.pi * tt / RAMP_S), 0.0)
        before = (t <= 0.0)[..., None]
        x = np.where(before, 0.0, w * y)
        v = np.where(before, 0.0, dw * y + w * dy)
        acc = np.where(before, 0.0, ddw * y + 2 * dw * dy + w * ddy)
        return x, v, acc

    def reference(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray]:
        x, v, _ = self.motion(t_s)
        return x, v

    @cached_property
    def max_speed_m_s(self) -> float:
        t = np.linspace(RAMP_S, RAMP_S + self.period_s, 20_000)
        return float(np.abs(self.motion(t)[1]).max())

    def clock_at(self, disp_m: float, *, rising: bool) -> float:
        """A switch into the wave starts it from its beginning (the blend takes the jump)."""
        return 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "base_hz": self.base_hz,
            "max_hz": self.max_hz,
            "low_m": self.low_m,
            "high_m": self.high_m,
            "seed": self.seed,
            "name": self.name,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Multisine:
        values = dict(data)
        unknown = sorted(set(values) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"unknown multisine field(s) {unknown}")
        return cls(**values)


def identification_wave(params: BellowParams, rate_hz: float, seed: int = 0) -> Multisine:
    """The default identification wave for a design bellow at a control rate."""
    base, top = default_band(params, rate_hz)
    return Multisine(base_hz=base, max_hz=top, seed=seed)
