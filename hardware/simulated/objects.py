"""Test objects in the lumen: what force each bellow feels at its displacement (model.md §1, §3).

Every object maps tip displacement x (m, positive inward) and velocity (m/s) of the five bellows to
the contact force on each (N, ≥ 0, pushing the tip outward). Objects are memoryless in (x, ẋ), so
the plant integrator can evaluate them at every substep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy._core.multiarray import interp as _compiled_interp
from numpy.typing import NDArray

from controller.contact.model import (
    GELATIN_IRREGULAR,
    GELATIN_ROUND,
    ThreePhaseParams,
    force_smooth,
)

FloatArray = NDArray[np.float64]

P_ATM_PA = 101_325.0
#: Relaxed lumen diameter for 80 % occlusion at 20.8 mm travel (model.md §1).
LUMEN_DIAMETER_M = 52e-3
#: Bellow base (6.5 mm) pad area: the largest area a bellow tip presses with (m²).
PAD_AREA_M2 = math.pi * (6.5e-3 / 2) ** 2


class ContactObject(Protocol):
    """Anything that returns contact forces for the five bellows."""

    @property
    def name(self) -> str: ...

    def force(self, disp_m: FloatArray, vel_m_s: FloatArray) -> FloatArray: ...


@dataclass(frozen=True)
class NoObject:
    """Free space: no contact force anywhere."""

    name: str = "none"

    def force(self, disp_m: FloatArray, vel_m_s: FloatArray) -> FloatArray:
        return np.zeros_like(disp_m)


# The grid and the tables stay writeable, though nothing writes them: np.interp asks numpy for
# a writeable contiguous array and so copies a read-only table (480 kB here) at every call,
# which made the contact force 15 µs a substep instead of 1 µs (a third of a twin's time).
_GRID_M = np.linspace(0.0, 30e-3, 30_001)
_TABLES: dict[ThreePhaseParams, FloatArray] = {}
_MAX_TABLES = 64


def _table(params: ThreePhaseParams) -> FloatArray:
    """The force table of a law on _GRID_M, computed once per law and shared, never written,
    by every rig holding it (a study builds thousands of rigs holding the same gel)."""
    table = _TABLES.get(params)
    if table is None:
        if len(_TABLES) >= _MAX_TABLES:
            _TABLES.clear()
        table = force_smooth(params, _GRID_M)
        _TABLES[params] = table
    return table


@dataclass
class ThreePhaseObject:
    """A solid object touched by bellow i at x_c,i, with the smooth three-phase law F(δ).

    The law is tabulated once on a fine grid of compression (1 µm up to 30 mm) and interpolated
    linearly at each substep: the table's error is below 1e-4 of the force and it costs one
    interpolation instead of four exponentials per bellow at 1 kHz. It calls the compiled
    function behind `np.interp` (numpy < 3 is pinned; a test checks it against np.interp):
    the wrapper's type checks cost twice the interpolation itself, ten times a control step.
    """

    params: ThreePhaseParams
    contact_m: FloatArray
    name: str = "three-phase"
    _grid_m: FloatArray = field(init=False, repr=False)
    _table_n: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.contact_m = np.asarray(self.contact_m, dtype=float)
        self._grid_m = _GRID_M
        self._table_n = _table(self.params)

    def force(self, disp_m: FloatArray, vel_m_s: FloatArray) -> FloatArray:
        delta = disp_m - self.contact_m
        force: FloatArray = _compiled_interp(delta, self._grid_m, self._table_n, 0.0, None)
        return force


@dataclass(frozen=True)
class Balloon:
    """Air-filled latex balloon: a gas spring that couples all five bellows (model.md §3).

    Bellow i pushes a spherical cap of volume V_i = π δ_i² (3R − δ_i)/3 into the balloon. The air is
    isothermal and the membrane bulges out between the bellows with compliance C_m (m³/Pa):

        (P0 + y)(V0 − Σ V_i + C_m y) = P0 V0,   P0 = p_atm + p_m0,  y = ΔP − p_m0 ≥ 0

    (the bulge is counted from the inflated rest state, so y = 0 at rest). Bellow i feels
    F_i = ΔP · min(π(2Rδ_i − δ_i²), A_pad) · (1 + h tanh(δ̇_i / 1 mm/s)): the hysteresis term makes
    the force larger while the bellow pushes in than while it retreats.

    Latex stiffens at large stretch: optionally the bulge V_m(y) = C_m y only up to the bulge
    volume V_k = `bulge_limit_v0` · V0, and grows with the smaller compliance C_k beyond it,
    V_m = V_k + C_k (y − y_k). Each branch is a quadratic in y, so the root stays closed-form.
    `bulge_limit_v0 = inf` (default) is the plain linear membrane of model.md §3.
    """

    radius_m: float = 34.3e-3 / 2
    inflation_pa: float = 1.6e3
    compliance_v0_per_p0: float = 7.75
    hysteresis: float = 0.15
    bulge_limit_v0: float = math.inf
    stiff_compliance_v0_per_p0: float = 0.5
    name: str = "balloon"

    def __post_init__(self) -> None:
        for name in (
            "radius_m",
            "compliance_v0_per_p0",
            "bulge_limit_v0",
            "stiff_compliance_v0_per_p0",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"Balloon.{name} must be > 0, got {getattr(self, name)}")
        if self.inflation_pa < 0 or not 0 <= self.hysteresis < 1:
            raise ValueError("Balloon.inflation_pa must be >= 0 and hysteresis in [0, 1)")

    @property
    def contact_m(self) -> float:
        return (LUMEN_DIAMETER_M - 2 * self.radius_m) / 2

    @property
    def volume_m3(self) -> float:
        return 4.0 / 3.0 * math.pi * self.radius_m**3

    def excess_pressure_pa(self, disp_m: FloatArray) -> float:
        """ΔP = p_m0 + y: gauge pressure of the balloon air for the bellows at disp_m (Pa)."""
        R = self.radius_m
        delta = np.clip(disp_m - self.contact_m, 0.0, R)
        pushed = float(np.sum(math.pi * delta**2 * (3 * R - delta) / 3))
        p0 = P_ATM_PA + self.inflation_pa
        v0 = self.volume_m3
        c_m = self.compliance_v0_per_p0 * v0 / p0
        y = self._gas_spring_root(p0, v0 - pushed, c_m, p0 * pushed)
        y_knee = self.bulge_limit_v0 * p0 / self.compliance_v0_per_p0  # C_m y_k = V_k
        if y > y_knee:
            c_k = self.stiff_compliance_v0_per_p0 * v0 / p0
            shift = (c_m - c_k) * y_knee  # V_m = c_k y + shift beyond the knee
            y = self._gas_spring_root(p0, v0 - pushed + shift, c_k, p0 * (pushed - shift))
        return self.inflation_pa + y

    @staticmethod
    def _gas_spring_root(p0: float, gas_m3: float, c: float, q: float) -> float:
        """Root y ≥ 0 of c y² + (gas + c p0) y − q = 0 (q ≥ 0), in the form exact as c → 0."""
        b = gas_m3 + c * p0
        return 2 * q / (b + math.sqrt(b * b + 4 * c * q))

    def force(self, disp_m: FloatArray, vel_m_s: FloatArray) -> FloatArray:
        R = self.radius_m
        delta = np.clip(disp_m - self.contact_m, 0.0, R)
        area = np.minimum(math.pi * (2 * R * delta - delta**2), PAD_AREA_M2)
        loading = 1.0 + self.hysteresis * np.tanh(vel_m_s / 1e-3)
        return self.excess_pressure_pa(disp_m) * area * loading


#: Object 1's radial profile: where each bellow first touches the irregular gelatin (m), around
#: the 16.2 mm of model.md (its widest extent, 21.3 mm, gives 15.35 mm for the nearest bellow).
IRREGULAR_CONTACT_M = np.array([15.4e-3, 16.0e-3, 16.9e-3, 16.3e-3, 16.4e-3])
ROUND_CONTACT_M = (LUMEN_DIAMETER_M - 22.5e-3) / 2

#: The preset objects, each with what the page says of it.
OBJECT_DESCRIPTIONS = {
    "none": "empty lumen: no contact",
    "gelatin-irregular": "irregular gelatin (the paper's object 1): each bellow touches it at "
    "its own depth",
    "gelatin-round": "round gelatin, 22.5 mm across (object 2)",
    "balloon": "intragastric balloon, 34.3 mm of air-filled latex (object 3): a gas spring "
    "that couples all five bellows",
}
OBJECT_NAMES = tuple(OBJECT_DESCRIPTIONS)


def make_object(name: str) -> ContactObject:
    """The preset object of that name (one of OBJECT_NAMES)."""
    if name == "none":
        return NoObject()
    if name == "gelatin-irregular":
        return ThreePhaseObject(GELATIN_IRREGULAR, IRREGULAR_CONTACT_M, name=name)
    if name == "gelatin-round":
        return ThreePhaseObject(GELATIN_ROUND, np.full(5, ROUND_CONTACT_M), name=name)
    if name == "balloon":
        return Balloon()
    raise ValueError(f"object must be one of {', '.join(OBJECT_NAMES)}; got {name!r}")
