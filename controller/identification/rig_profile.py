"""A rig's own bellows from an identification run: per-bellow parameters and what fixed each.

`identify` runs the regulator and mechanics fits (controller.identification.regulator,
controller.identification.mechanics) on every bellow and turns the coefficients into the parameters
of model.md §2:

    A_b = 1 / (1/A_b)            contact-force data; otherwise the geometry (the design A_b)
    k0, k2, c, m = ratio · A_b   each ratio the data fix; m usually from the defaults
    τ_p, g, b, θ                 the regulator fit (without a pressure sensor: τ_p and θ, and
                                 g = 1, b = 0 from the defaults, as g only scales the ratios)

Every parameter carries its source ("data", "geometry" or "default") and, from data, its 95 %
interval; nothing the data cannot fix is invented. A parameter the fit gives outside its physical
range (a negative damping, say) falls back to the design value with its source saying so.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controller.identification.common import Estimate
from controller.identification.mechanics import MechanicsFit, fit_mechanics, fit_without_pressure
from controller.identification.regulator import RegulatorFit, fit_regulator
from controller.model.params import BellowParams

FloatArray = NDArray[np.float64]

#: BellowParams fields a profile identifies, with the mechanics ratio each comes from.
_RATIOS = {
    "mass_kg": "mass_per_area",
    "damping_n_s_per_m": "damping_per_area",
    "stiffness_n_per_m": "stiffness_per_area",
    "hardening_n_per_m3": "hardening_per_area",
}


@dataclass(frozen=True)
class BellowIdentity:
    """One bellow: its parameters, where each came from, its 95 % intervals (SI, from data
    only), the held-out NRMSE of its fits, and the pressure-equivalent sensor offset (Pa)."""

    params: BellowParams
    sources: dict[str, str]
    ci95: dict[str, float]
    ratios: dict[str, Estimate]
    nrmse_pressure: float
    nrmse_mechanics: float
    offset_pa: float
    dead_time_s: float

    def to_dict(self) -> dict[str, Any]:
        values = {name: getattr(self.params, name) for name in self.sources}
        return {
            "params": values,
            "sources": dict(self.sources),
            "ci95": dict(self.ci95),
            "ratios": {k: v.to_dict() for k, v in self.ratios.items()},
            "nrmse_pressure": _finite(self.nrmse_pressure),
            "nrmse_mechanics": _finite(self.nrmse_mechanics),
            "offset_pa": self.offset_pa,
            "dead_time_s": self.dead_time_s,
        }


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


@dataclass(frozen=True)
class RigIdentification:
    """Every bellow's identity and the run's facts: control rate, whether pressure was
    measured, and the largest dead time (the delay the controller should assume)."""

    bellows: tuple[BellowIdentity, ...]
    rate_hz: float
    pressure_measured: bool
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def models(self) -> tuple[BellowParams, ...]:
        return tuple(b.params for b in self.bellows)

    @property
    def delay_s(self) -> float:
        return max(b.dead_time_s for b in self.bellows)

    def to_dict(self) -> dict[str, Any]:
        return {
            "rate_hz": self.rate_hz,
            "pressure_measured": self.pressure_measured,
            "delay_s": self.delay_s,
            "bellows": [b.to_dict() for b in self.bellows],
            "notes": list(self.notes),
        }


def models_from_dict(data: dict[str, Any], design: BellowParams) -> tuple[BellowParams, ...]:
    """The per-bellow models of a stored identification (`RigIdentification.to_dict`), on the
    design's limits and travel."""
    return tuple(replace(design, **bellow["params"]) for bellow in data["bellows"])


def _from_data(
    name: str,
    value: float,
    ci: float,
    params: dict[str, float],
    sources: dict[str, str],
    intervals: dict[str, float],
) -> None:
    if value > 0 and math.isfinite(value):
        params[name], sources[name], intervals[name] = value, "data", ci
    else:
        sources[name] = "default (the fit gave an invalid value)"


def _bellow(
    design: BellowParams, regulator: RegulatorFit | None, mechanics: MechanicsFit
) -> BellowIdentity:
    terms = mechanics.terms
    params: dict[str, float] = {}
    sources = {
        name: "default"
        for name in (*_RATIOS, "area_m2", "pressure_lag_s", "regulator_gain", "regulator_offset_pa")
    }
    sources["area_m2"] = "geometry"
    intervals: dict[str, float] = {}
    inverse = terms.get("inverse_area")
    area = design.area_m2
    if inverse is not None and inverse.identified and inverse.value > 0:
        area = 1.0 / inverse.value
        params["area_m2"], sources["area_m2"] = area, "data"
        intervals["area_m2"] = area * inverse.ci95 / inverse.value
    for name, ratio in _RATIOS.items():
        est = terms[ratio]
        if est.identified:
            _from_data(name, est.value * area, est.ci95 * area, params, sources, intervals)
    lag = regulator.lag_s if regulator is not None else mechanics.lag_s
    if lag is not None and lag.identified:
        _from_data("pressure_lag_s", lag.value, lag.ci95, params, sources, intervals)
    if regulator is not None:
        if regulator.gain.identified:
            _from_data(
                "regulator_gain",
                regulator.gain.value,
                regulator.gain.ci95,
                params,
                sources,
                intervals,
            )
        params["regulator_offset_pa"] = regulator.offset_pa.value
        sources["regulator_offset_pa"] = "data"
        intervals["regulator_offset_pa"] = regulator.offset_pa.ci95
    dead = regulator.dead_time_s if regulator is not None else mechanics.dead_time_s
    return BellowIdentity(
        params=replace(design, **params),
        sources=sources,
        ci95=intervals,
        ratios=dict(terms),
        nrmse_pressure=regulator.nrmse if regulator is not None else math.nan,
        nrmse_mechanics=mechanics.nrmse,
        offset_pa=terms["offset_pa"].value,
        dead_time_s=0.0 if dead is None else max(dead.value, 0.0),
    )


def identify(
    dt_s: float,
    command_pa: FloatArray,
    disp_m: FloatArray,
    force_n: FloatArray,
    pressure_pa: FloatArray | None,
    design: BellowParams,
    progress: Callable[[int, int], None] | None = None,
) -> RigIdentification:
    """Identify every bellow of a run: arrays (N, bellows) in SI units; pressure_pa None when
    the rig has no pressure sensor. progress(done, bellows) after each bellow."""
    bellows = []
    n = disp_m.shape[1]
    for i in range(n):
        if pressure_pa is not None:
            regulator: RegulatorFit | None = fit_regulator(
                command_pa[:, i], pressure_pa[:, i], dt_s
            )
            mechanics = fit_mechanics(dt_s, disp_m[:, i], pressure_pa[:, i], force_n[:, i])
        else:
            regulator = None
            mechanics = fit_without_pressure(dt_s, command_pa[:, i], disp_m[:, i], force_n[:, i])
        bellows.append(_bellow(design, regulator, mechanics))
        if progress is not None:
            progress(i + 1, n)
    notes = []
    if pressure_pa is None:
        notes.append(
            "no pressure sensor: the regulator gain and offset are not identifiable (taken as "
            "1 and 0); the mechanical ratios are per unit regulator gain"
        )
    if not any(b.sources["area_m2"] == "data" for b in bellows):
        notes.append(
            "no contact force in the record: A_b is the geometry's; m, c, k0, k2 are the "
            "identified ratios times it"
        )
    return RigIdentification(tuple(bellows), 1.0 / dt_s, pressure_pa is not None, tuple(notes))
