"""Desired bellow displacements: raised-cosine contraction waves (model.md §6, geometry §1).

Bellow i follows x_d,i(t) = ½ A_i (1 − cos(2π f t − φ_i)) from rest: 0 is relaxed, A_i is the
full inward stroke reached half a period after the bellow starts. φ_i is a phase *lag*: bellow i
stays relaxed (x_d = ẋ_d = 0) until its start time φ_i / (2π f) and then runs the same wave. So
every bellow starts relaxed at t = 0, the reference is continuous in position and velocity
(the raised cosine leaves 0 with zero slope), and from t = φ_i/(2π f) on it is the periodic wave
½ A_i (1 − cos(2π f t − φ_i)). Phases are confined to [0, 2π), so after the first period every
bellow is in its periodic regime (the metrics discard that first period).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Final, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.model import validation as check

FloatArray = NDArray[np.float64]

N_BELLOWS: Final = 5
SYMMETRIC_STROKE_M: Final = 20.8e-3  # 80 % symmetric occlusion [paper]
MAX_STROKE_M: Final = 31.2e-3  # one bellow closing the lumen (100 % asymmetric) [derived]
MAX_FREQUENCY_HZ: Final = 0.5  # the paper's low-frequency band
POSTPRANDIAL_AMPLITUDE_M: Final = 16e-3
MOTILITY_FREQUENCY_HZ: Final = 0.05  # 3 contractions per minute

MODES: Final = ("fasting", "postprandial", "custom")
MODE_ADMITTANCE_DEFAULT: Final[dict[str, bool]] = {"fasting": False, "postprandial": True}


def _ones() -> tuple[float, ...]:
    return (1.0,) * N_BELLOWS


def _zeros() -> tuple[float, ...]:
    return (0.0,) * N_BELLOWS


@dataclass(frozen=True)
class Trajectory:
    """A raised-cosine wave per bellow: amplitude A_i (m), frequency f (Hz), phase lag φ_i (rad).

    A_i = amplitude_m · amplitude_scale[i], except the `asymmetric_bellow` (if any), whose stroke
    is asymmetric_amplitude_m regardless of its scale. Every A_i must fit the 31.2 mm travel.
    """

    amplitude_m: float = SYMMETRIC_STROKE_M
    frequency_hz: float = 0.1
    amplitude_scale: tuple[float, ...] = field(default_factory=_ones)
    phase_rad: tuple[float, ...] = field(default_factory=_zeros)
    asymmetric_bellow: int | None = None
    asymmetric_amplitude_m: float = MAX_STROKE_M
    name: str = "custom"
    kind: Literal["raised_cosine"] = "raised_cosine"

    def __post_init__(self) -> None:
        # Lists (e.g. from JSON) are stored as tuples of floats so the instance stays hashable.
        object.__setattr__(
            self, "amplitude_scale", _floats("amplitude_scale", self.amplitude_scale)
        )
        object.__setattr__(self, "phase_rad", _floats("phase_rad", self.phase_rad))
        _in_range("amplitude_m", self.amplitude_m, MAX_STROKE_M)
        _in_range("frequency_hz", self.frequency_hz, MAX_FREQUENCY_HZ)
        _in_range("asymmetric_amplitude_m", self.asymmetric_amplitude_m, MAX_STROKE_M)
        for i, scale in enumerate(self.amplitude_scale):
            check.non_negative(f"amplitude_scale[{i}]", scale)
            if self.amplitude_m * scale > MAX_STROKE_M * (1 + 1e-12):
                raise ValueError(
                    f"amplitude_scale[{i}] = {scale} makes a stroke of "
                    f"{self.amplitude_m * scale * 1e3:.2f} mm, beyond the {MAX_STROKE_M * 1e3} mm "
                    "travel"
                )
        for i, phase in enumerate(self.phase_rad):
            if not (math.isfinite(phase) and 0.0 <= phase < 2 * math.pi):
                raise ValueError(
                    f"phase_rad[{i}] must be a lag in [0, 2π), got {phase!r}; "
                    "wrap it with phase % (2 * math.pi)"
                )
        bellow = self.asymmetric_bellow
        if bellow is not None and (
            isinstance(bellow, bool) or not isinstance(bellow, int) or not 0 <= bellow < N_BELLOWS
        ):
            raise ValueError(
                f"asymmetric_bellow must be None or 0..{N_BELLOWS - 1}, got {bellow!r}"
            )
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        if self.kind != "raised_cosine":
            raise ValueError(f"kind must be 'raised_cosine', got {self.kind!r}")

    @property
    def period_s(self) -> float:
        """One contraction period 1/f (s)."""
        return 1.0 / self.frequency_hz

    @property
    def amplitudes_m(self) -> FloatArray:
        """Full stroke A_i of every bellow (m), shape (5,)."""
        amplitudes = self.amplitude_m * np.asarray(self.amplitude_scale)
        if self.asymmetric_bellow is not None:
            amplitudes[self.asymmetric_bellow] = self.asymmetric_amplitude_m
        return amplitudes

    @cached_property
    def _phase_array(self) -> FloatArray:
        # Cached: `reference` runs every control step. cached_property writes the instance dict
        # directly, so it works on this frozen dataclass.
        return np.asarray(self.phase_rad, dtype=float)

    @cached_property
    def _half_amplitude_m(self) -> FloatArray:
        return 0.5 * self.amplitudes_m

    @property
    def start_s(self) -> tuple[float, ...]:
        """Time at which each bellow leaves rest, φ_i / (2π f) (s)."""
        return tuple(phase / (2 * math.pi * self.frequency_hz) for phase in self.phase_rad)

    def reference(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray]:
        """x_d (m) and ẋ_d (m/s) at time(s) t_s (s): shape (5,) for a scalar, t.shape + (5,) else.

        x_d = ½ A_i (1 − cos θ_i), ẋ_d = ½ A_i · 2π f · sin θ_i, θ_i = 2π f t − φ_i, and both are
        0 while θ_i ≤ 0 (before the bellow's start, including t < 0).
        """
        x_d, xdot_d, _ = self.motion(t_s)
        return x_d, xdot_d

    def motion(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """x_d (m), ẋ_d (m/s) and ẍ_d = ½ A_i (2π f)² cos θ_i (m/s²), shaped as `reference`.

        The acceleration steps from 0 to ½ A_i (2π f)² when a bellow starts (a raised cosine
        leaves rest with zero velocity but not zero acceleration).
        """
        omega_rad_s = 2 * math.pi * self.frequency_hz
        if isinstance(t_s, float):  # the control step's case: no 0-d array to build
            theta = omega_rad_s * t_s - self._phase_array
        else:
            theta = omega_rad_s * np.asarray(t_s, dtype=float)[..., None] - self._phase_array
        half_amplitude = self._half_amplitude_m
        running = theta > 0.0
        cos_theta = np.cos(theta)
        x_d = np.where(running, half_amplitude * (1.0 - cos_theta), 0.0)
        xdot_d = np.where(running, half_amplitude * omega_rad_s * np.sin(theta), 0.0)
        xddot_d = np.where(running, half_amplitude * omega_rad_s**2 * cos_theta, 0.0)
        return x_d, xdot_d, xddot_d

    @property
    def max_speed_m_s(self) -> float:
        """Largest |ẋ_d| of any bellow, ½ A_i · 2π f (m/s)."""
        return float(self._half_amplitude_m.max()) * 2 * math.pi * self.frequency_hz

    def clock_at(self, disp_m: float, *, rising: bool) -> float:
        """Time on this wave's clock at which bellow 0 is at disp_m (m), on the rising half or
        the falling one; a position beyond the stroke maps to its peak."""
        amplitude = float(self.amplitudes_m[0])
        fraction = min(max(disp_m / amplitude, 0.0), 1.0) if amplitude > 0 else 0.0
        theta = math.acos(1.0 - 2.0 * fraction)  # in [0, π]: the rising half
        if not rising:
            theta = 2.0 * math.pi - theta
        return (theta + self.phase_rad[0]) / (2.0 * math.pi * self.frequency_hz)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values; `from_dict` inverts it."""
        return {
            "kind": self.kind,
            "amplitude_m": self.amplitude_m,
            "frequency_hz": self.frequency_hz,
            "amplitude_scale": list(self.amplitude_scale),
            "phase_rad": list(self.phase_rad),
            "asymmetric_bellow": self.asymmetric_bellow,
            "asymmetric_amplitude_m": self.asymmetric_amplitude_m,
            "name": self.name,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Trajectory:
        """Build from `to_dict` output; missing keys take defaults, unknown keys are refused."""
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown trajectory field(s) {unknown}; valid: {sorted(known)}")
        return cls(**dict(data))


class Wave(Protocol):
    """What a run's desired motion needs of a wave: the raised cosine (`Trajectory`) or the
    identification multisine (`controller.identification.excitation.Multisine`)."""

    @property
    def name(self) -> str: ...

    @property
    def period_s(self) -> float: ...

    @property
    def frequency_hz(self) -> float: ...

    @property
    def start_s(self) -> tuple[float, ...]: ...

    @property
    def max_speed_m_s(self) -> float: ...

    def motion(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]: ...

    def reference(self, t_s: float | ArrayLike) -> tuple[FloatArray, FloatArray]: ...

    def clock_at(self, disp_m: float, *, rising: bool) -> float: ...

    def to_dict(self) -> dict[str, Any]: ...


def _floats(name: str, values: Sequence[float]) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be {N_BELLOWS} numbers, got {values!r}") from exc
    if len(out) != N_BELLOWS:
        raise ValueError(f"{name} must have {N_BELLOWS} entries (one per bellow), got {len(out)}")
    return out


def _in_range(name: str, value: float, upper: float) -> None:
    if not (math.isfinite(value) and 0.0 < value <= upper):
        raise ValueError(f"{name} must be in (0, {upper:g}], got {value!r}")


def peristaltic_phases(n: int = N_BELLOWS) -> tuple[float, ...]:
    """Lags 2π i / n: a wave that travels once round the ring per period."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be an int >= 1, got {n!r}")
    return tuple(2 * math.pi * i / n for i in range(n))


def fasting(asymmetric_bellow: int | None = None) -> Trajectory:
    """Migrating motor complex: full 20.8 mm stroke at 3 per minute; optionally one bellow to
    31.2 mm (100 % asymmetric occlusion). Admittance off by default."""
    return Trajectory(
        amplitude_m=SYMMETRIC_STROKE_M,
        frequency_hz=MOTILITY_FREQUENCY_HZ,
        asymmetric_bellow=asymmetric_bellow,
        name="fasting",
    )


def postprandial() -> Trajectory:
    """Storage and mixing: 16 mm waves at 3 per minute that yield to the contents.

    Admittance on by default.
    """
    return Trajectory(
        amplitude_m=POSTPRANDIAL_AMPLITUDE_M,
        frequency_hz=MOTILITY_FREQUENCY_HZ,
        name="postprandial",
    )


def custom(
    amplitude_m: float = SYMMETRIC_STROKE_M,
    frequency_hz: float = 0.1,
    amplitude_scale: Sequence[float] | None = None,
    phase_rad: Sequence[float] | None = None,
    asymmetric_bellow: int | None = None,
) -> Trajectory:
    """The paper's experiments: a low-frequency sinusoid with per-bellow amplitude and phase."""
    return Trajectory(
        amplitude_m=amplitude_m,
        frequency_hz=frequency_hz,
        amplitude_scale=tuple(amplitude_scale) if amplitude_scale is not None else _ones(),
        phase_rad=tuple(phase_rad) if phase_rad is not None else _zeros(),
        asymmetric_bellow=asymmetric_bellow,
        name="custom",
    )


_PRESETS: Final[dict[str, Callable[[], Trajectory]]] = {
    "fasting": fasting,
    "postprandial": postprandial,
    "custom": custom,
}


def preset(mode: str) -> Trajectory:
    """The default trajectory of a motility mode: "fasting", "postprandial" or "custom"."""
    try:
        factory = _PRESETS[mode]
    except KeyError:
        raise ValueError(f"unknown mode {mode!r}; valid modes: {', '.join(MODES)}") from None
    return factory()
