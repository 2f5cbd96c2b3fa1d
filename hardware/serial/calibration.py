"""Device counts <-> SI units, in one place.

Readings: `si = (counts - offset) * per_count`, per bellow and per quantity: displacement (m,
positive inward), force (N), chamber pressure (Pa). Commands: `pressure_pa = counts *
command_pa_per_count`. The device announces its calibration in HELLO; a lab calibration file
(`CountsCalibration.from_file`) overrides it.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

INT16_MIN = -32768
INT16_MAX = 32767

_SCALES = ("disp_m_per_count", "force_n_per_count", "pressure_pa_per_count")
_OFFSETS = ("disp_offset_counts", "force_offset_counts", "pressure_offset_counts")


def _check_scales(name: str, values: tuple[float, ...]) -> None:
    for i, v in enumerate(values):
        if not math.isfinite(v) or v == 0.0:
            raise ValueError(
                f"CountsCalibration.{name}[{i}]: must be finite and nonzero, got {v!r}"
            )


def _check_offsets(name: str, values: tuple[int, ...]) -> None:
    for i, v in enumerate(values):
        if not INT16_MIN <= v <= INT16_MAX:
            raise ValueError(f"CountsCalibration.{name}[{i}]: must fit int16, got {v!r}")


@dataclass(frozen=True)
class CountsCalibration:
    """Linear calibration of every bellow's sensors, and the command scale (see module doc):
    device counts <-> SI. (A stored contact-model fit is backend.db.models.Calibration.)"""

    disp_m_per_count: tuple[float, ...]
    disp_offset_counts: tuple[int, ...]
    force_n_per_count: tuple[float, ...]
    force_offset_counts: tuple[int, ...]
    pressure_pa_per_count: tuple[float, ...]
    pressure_offset_counts: tuple[int, ...]
    command_pa_per_count: float
    _arrays: dict[str, NDArray[Any]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = len(self.disp_m_per_count)
        for name in (*_SCALES, *_OFFSETS):
            values = getattr(self, name)
            if len(values) != n or n == 0:
                raise ValueError(
                    f"CountsCalibration.{name}: expected {n} values (>= 1), found {len(values)}"
                )
        for name in _SCALES:
            _check_scales(name, getattr(self, name))
        for name in _OFFSETS:
            _check_offsets(name, getattr(self, name))
        if not math.isfinite(self.command_pa_per_count) or self.command_pa_per_count <= 0.0:
            raise ValueError(
                f"CountsCalibration.command_pa_per_count: must be finite and > 0, "
                f"got {self.command_pa_per_count!r}"
            )
        arrays = {name: np.asarray(getattr(self, name), dtype=np.float64) for name in _SCALES}
        arrays.update(
            {name: np.asarray(getattr(self, name), dtype=np.float64) for name in _OFFSETS}
        )
        object.__setattr__(self, "_arrays", arrays)

    @property
    def n_bellows(self) -> int:
        return len(self.disp_m_per_count)

    @classmethod
    def uniform(
        cls,
        n_bellows: int,
        *,
        disp_m_per_count: float = 1e-6,
        force_n_per_count: float = 2e-4,
        pressure_pa_per_count: float = 10.0,
        command_pa_per_count: float = 10.0,
    ) -> CountsCalibration:
        """The same scales and zero offsets on every bellow."""
        zeros = (0,) * n_bellows
        return cls(
            disp_m_per_count=(disp_m_per_count,) * n_bellows,
            disp_offset_counts=zeros,
            force_n_per_count=(force_n_per_count,) * n_bellows,
            force_offset_counts=zeros,
            pressure_pa_per_count=(pressure_pa_per_count,) * n_bellows,
            pressure_offset_counts=zeros,
            command_pa_per_count=command_pa_per_count,
        )

    # -- counts -> SI ---------------------------------------------------------------------
    def _to_si(self, counts: ArrayLike, scale: str, offset: str) -> FloatArray:
        c = np.asarray(counts, dtype=np.float64)
        return (c - self._arrays[offset]) * self._arrays[scale]

    def disp_m(self, counts: ArrayLike) -> FloatArray:
        """disp_m = (counts - disp_offset_counts) * disp_m_per_count, per bellow (m)."""
        return self._to_si(counts, "disp_m_per_count", "disp_offset_counts")

    def force_n(self, counts: ArrayLike) -> FloatArray:
        """force_n = (counts - force_offset_counts) * force_n_per_count, per bellow (N)."""
        return self._to_si(counts, "force_n_per_count", "force_offset_counts")

    def pressure_pa(self, counts: ArrayLike) -> FloatArray:
        """pressure_pa = (counts - pressure_offset_counts) * pressure_pa_per_count (Pa)."""
        return self._to_si(counts, "pressure_pa_per_count", "pressure_offset_counts")

    def force_n_of(self, bellow: int, counts: int) -> float:
        """Force (N) of one bellow's raw count, e.g. the value of a FORCE_LIMIT fault."""
        return (counts - self.force_offset_counts[bellow]) * self.force_n_per_count[bellow]

    def command_pa(self, counts: ArrayLike) -> FloatArray:
        """Set-point in Pa of command counts: counts * command_pa_per_count."""
        return np.asarray(counts, dtype=np.float64) * self.command_pa_per_count

    # -- SI -> counts (nearest count, saturated to int16) ------------------------------------
    def _to_counts(self, si: ArrayLike, scale: str, offset: str) -> IntArray:
        c = np.rint(np.asarray(si, dtype=np.float64) / self._arrays[scale] + self._arrays[offset])
        return np.clip(c, INT16_MIN, INT16_MAX).astype(np.int64)

    def disp_counts(self, disp_m: ArrayLike) -> IntArray:
        return self._to_counts(disp_m, "disp_m_per_count", "disp_offset_counts")

    def force_counts(self, force_n: ArrayLike) -> IntArray:
        return self._to_counts(force_n, "force_n_per_count", "force_offset_counts")

    def pressure_counts(self, pressure_pa: ArrayLike) -> IntArray:
        return self._to_counts(pressure_pa, "pressure_pa_per_count", "pressure_offset_counts")

    def command_counts(
        self, pressure_pa: ArrayLike, min_pa: float = -math.inf, max_pa: float = math.inf
    ) -> IntArray:
        """Nearest command counts of set-points in Pa, kept inside [min_pa, max_pa] and int16.

        The limits are applied in counts (ceil/floor), so the sent set-point never crosses them.
        """
        s = self.command_pa_per_count
        lo = max(INT16_MIN, math.ceil(min_pa / s)) if math.isfinite(min_pa) else INT16_MIN
        hi = min(INT16_MAX, math.floor(max_pa / s)) if math.isfinite(max_pa) else INT16_MAX
        c = np.rint(np.asarray(pressure_pa, dtype=np.float64) / s)
        return np.clip(c, lo, hi).astype(np.int64)

    # -- files ------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("_arrays", None)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CountsCalibration:
        """From a mapping of the field names; a scalar is used for every bellow."""
        missing = [k for k in (*_SCALES, *_OFFSETS, "command_pa_per_count") if k not in data]
        if missing:
            raise ValueError(f"CountsCalibration: missing fields {missing}")
        n = next((len(data[k]) for k in (*_SCALES, *_OFFSETS) if isinstance(data[k], list)), 5)
        n = int(data.get("n_bellows", n))

        def vec(key: str, kind: type) -> tuple[Any, ...]:
            v = data[key]
            return tuple(kind(x) for x in v) if isinstance(v, list) else (kind(v),) * n

        return cls(
            **{k: vec(k, float) for k in _SCALES},
            **{k: vec(k, int) for k in _OFFSETS},
            command_pa_per_count=float(data["command_pa_per_count"]),
        )

    @classmethod
    def from_file(cls, path: str | Path) -> CountsCalibration:
        """Read a calibration JSON file (the keys of `to_dict`)."""
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"Calibration file {path}: {exc}") from exc
        if not isinstance(data, dict):
            raise ValueError(f"Calibration file {path}: expected a JSON object")
        return cls.from_dict(data)

    def to_file(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")
