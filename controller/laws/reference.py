"""What the inner loop tracks, and the pressure and command that hold a bellow on it.

A reference point is x_r, ẋ_r, ẍ_r of every bellow at one instant. On the design model of
model.md §2 the pressure that keeps the tip exactly on it, with the contact force F and the
learned force offset d_F, is

    p_ref = (m ẍ_r + c ẋ_r + k(x_r) x_r + F + d_F) / A_b

and the command held over one period that takes the regulator, ṗ = (u + d_p − p)/τ_p, from
p_ref(t_k) to p_ref(t_{k+1}) exactly is, with a = e^{−T/τ_p},

    u_ff = (p_ref(t_{k+1}) − a p_ref(t_k)) / (1 − a) − d_p

the equilibrium input u_eq of a reference at rest (ẋ_r = ẍ_r = 0, both samples equal) and its
exact extension to a moving one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller.model.discrete_model import PlantArrays

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class ReferencePoint:
    """x_r (m), ẋ_r (m/s) and ẍ_r (m/s²) of every bellow at one instant, each (n,)."""

    disp_m: FloatArray
    vel_m_s: FloatArray
    acc_m_s2: FloatArray

    @classmethod
    def at_rest(cls, disp_m: FloatArray) -> ReferencePoint:
        zero = np.zeros_like(disp_m)
        return cls(disp_m, zero, zero.copy())

    def shifted(self, offsets: tuple[FloatArray, FloatArray, FloatArray]) -> ReferencePoint:
        """This point plus (Δx, Δẋ, Δẍ), e.g. the admittance offsets."""
        dx, dv, da = offsets
        return ReferencePoint(self.disp_m + dx, self.vel_m_s + dv, self.acc_m_s2 + da)


def reference_pressure_pa(
    plant: PlantArrays, ref: ReferencePoint, force_n: FloatArray, force_offset_n: FloatArray
) -> FloatArray:
    """p_ref (Pa) that holds each bellow's model on `ref` against F + d_F (N)."""
    x = ref.disp_m
    spring_n = (plant.stiffness_n_per_m + plant.hardening_n_per_m3 * x * x) * x
    inertia_n = plant.mass_kg * ref.acc_m_s2 + plant.damping_n_s_per_m * ref.vel_m_s
    return np.asarray((inertia_n + spring_n + force_n + force_offset_n) / plant.area_m2)


class Feedforward:
    """u_ff of the module docstring for one control period dt_s, per bellow model."""

    def __init__(self, plant: PlantArrays, dt_s: float) -> None:
        self.plant = plant
        self.decay = np.exp(-dt_s / plant.pressure_lag_s)

    def command_pa(
        self, p_now_pa: FloatArray, p_next_pa: FloatArray, offset_pa: FloatArray | float
    ) -> FloatArray:
        """The held command (Pa) that moves each model's regulator from p_now to p_next."""
        a = self.decay
        return np.asarray((p_next_pa - a * p_now_pa) / (1.0 - a) - offset_pa)
