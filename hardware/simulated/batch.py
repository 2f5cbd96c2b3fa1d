"""Many simulated rigs advanced in lockstep: one batched plant for N points of a study.

Each point is a `SimulatedRig` built as a single run builds it (its seed draws its bellows'
perturbation and its sensor noise, its object, its options); `BatchRig` stacks their exact ZOH
substep maps into one (5N, 3, 5) array so that one matmul per substep advances every bellow of
every point, evaluates objects of the same law together (one interpolation for all points that
touch the same gelatin, whatever their contact points), and draws each point's noise from that
point's own generator in the order its single run would. So a point simulated in a batch is the
point simulated alone, to rounding.

Restrictions, checked at construction: every rig has the same substep and sensor delay, and no
actuator effect (valves, friction, latency: their substep loop is per rig; such points run alone).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hardware.rig import N_BELLOWS, Reading
from hardware.simulated.objects import (
    P_ATM_PA,
    PAD_AREA_M2,
    Balloon,
    ContactObject,
    NoObject,
    ThreePhaseObject,
)
from hardware.simulated.rig import (
    SimulatedRig,
    SimulationOptions,
    _quantise,
    end_stops,
    integrate_substeps,
)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class BatchReading:
    """One sample of every bellow of every point, (5N,) each; pressure None if unmeasured."""

    disp_m: FloatArray
    force_n: FloatArray
    pressure_pa: FloatArray | None


class BatchRig:
    """The plants of N points (5N bellows, point j owning bellows 5j … 5j + 4).

    The batch twin of `SimulatedRig`: the same plant step (`rig.integrate_substeps`,
    `rig.end_stops`, each rig's `_zoh`), with what only a study needs on top (per-point vent,
    objects evaluated by group, each point's generator). Kept beside the single rig rather than
    serving as it, because the single rig is the `Rig` of a live run and carries the actuator
    effects a batch refuses (SimulatedRig's docstring). One test holds them equal, bit for bit:
    tests/unit/loop/test_batch_loop.py::test_batched_points_equal_their_single_runs_bit_for_bit.
    """

    def __init__(self, rigs: list[SimulatedRig]) -> None:
        if not rigs:
            raise ValueError("a batch needs at least one rig")
        first = rigs[0].options
        for rig in rigs:
            o = rig.options
            if o.effects_on:
                raise ValueError("a batch cannot hold rigs with actuator effects; run them alone")
            if (o.substep_s, o.delay_steps, o.measure_pressure) != (
                first.substep_s,
                first.delay_steps,
                first.measure_pressure,
            ):
                raise ValueError("every rig of a batch needs the same substep, delay and sensors")
        self.rigs = rigs
        self.n = N_BELLOWS * len(rigs)
        self._Z = np.concatenate([rig._Z for rig in rigs])
        self.force_n = np.concatenate([rig.force_n for rig in rigs])
        self._u_pa = np.zeros(self.n)
        self._gain = np.concatenate([rig.regulator_gain for rig in rigs])
        self._offset = np.concatenate([rig.regulator_offset_pa for rig in rigs])
        design = rigs[0].design
        self._limits = (design.pressure_min_pa, design.pressure_max_pa)
        self._travel = (first.travel_min_m, first.travel_max_m)
        self._groups = _object_groups(rigs)
        self._maps: dict[float, tuple[FloatArray, FloatArray]] = {}
        first_reading = _stack([rig.read() for rig in rigs])
        self._readings: deque[BatchReading] = deque([first_reading], maxlen=first.delay_steps + 1)
        self.t_s = 0.0

    def read(self) -> BatchReading:
        return self._readings[0]

    def declared_delay_s(self, dt_s: float) -> float:
        return self.rigs[0].declared_delay_s(dt_s)

    def command(self, pressure_pa: FloatArray) -> None:
        u = np.clip(np.asarray(pressure_pa, dtype=float), *self._limits)
        self._u_pa = self._gain * u + self._offset

    def vent(self, points: NDArray[np.bool_] | None = None) -> None:
        """Vent every point (or the points where `points` is True): command and pressure 0."""
        mask = np.ones(self.n, dtype=bool) if points is None else np.repeat(points, N_BELLOWS)
        self._u_pa[mask] = 0.0
        self._Z[mask, 2] = 0.0

    def _zoh(self, h_s: float) -> tuple[FloatArray, FloatArray]:
        cached = self._maps.get(h_s)
        if cached is None:
            parts = [rig._zoh(h_s) for rig in self.rigs]
            cached = (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))
            self._maps[h_s] = cached
        return cached

    def advance(self, dt_s: float) -> None:
        """Integrate every plant over dt_s exactly as `SimulatedRig.advance` does."""
        n_sub = max(1, math.ceil(dt_s / self.rigs[0].options.substep_s - 1e-9))
        M, G_u = self._zoh(dt_s / n_sub)
        contact = self._contact if self._groups else None
        self.force_n = integrate_substeps(self._Z, M, G_u * self._u_pa[:, None], n_sub, contact)
        end_stops(self._Z, *self._travel)
        self.t_s += dt_s
        self._readings.append(self._sense())

    def _contact(self, x: FloatArray, v: FloatArray) -> FloatArray:
        force = np.zeros(self.n)
        for group in self._groups:
            force[group.index] = group.force(x[group.index], v[group.index])
        return force

    def _sense(self) -> BatchReading:
        o = self.rigs[0].options
        Z, n = self._Z, self.n
        noise = np.empty((3, n))
        for j, rig in enumerate(self.rigs):  # each point's own generator, in its own order
            noise[:, N_BELLOWS * j : N_BELLOWS * (j + 1)] = rig._rng.standard_normal((3, N_BELLOWS))
        opts = [rig.options for rig in self.rigs]
        disp = Z[:, 0] + _per_bellow(opts, "disp_noise_m") * noise[0]
        force = self.force_n + _per_bellow(opts, "force_noise_n") * noise[1]
        press = Z[:, 2] + _per_bellow(opts, "pressure_noise_pa") * noise[2]
        return BatchReading(
            disp_m=_quantise_each(disp, opts, "disp_lsb_m"),
            force_n=np.maximum(_quantise_each(force, opts, "force_lsb_n"), 0.0),
            pressure_pa=_quantise_each(press, opts, "pressure_lsb_pa")
            if o.measure_pressure
            else None,
        )


def _per_bellow(options: list[SimulationOptions], name: str) -> FloatArray:
    return np.repeat(np.array([getattr(o, name) for o in options], dtype=float), N_BELLOWS)


def _quantise_each(x: FloatArray, options: list[SimulationOptions], name: str) -> FloatArray:
    """`_quantise` with each point's own LSB (the same rounding as a single rig)."""
    lsbs = [getattr(o, name) for o in options]
    if all(lsb == lsbs[0] for lsb in lsbs):
        return _quantise(x, lsbs[0])
    out = x.copy()
    for j, lsb in enumerate(lsbs):
        part = slice(N_BELLOWS * j, N_BELLOWS * (j + 1))
        out[part] = _quantise(x[part], lsb)
    return out


def _stack(readings: list[Reading]) -> BatchReading:
    pressure = None
    if all(r.pressure_pa is not None for r in readings):
        pressure = np.concatenate([r.pressure_pa for r in readings if r.pressure_pa is not None])
    return BatchReading(
        np.concatenate([r.disp_m for r in readings]),
        np.concatenate([r.force_n for r in readings]),
        pressure,
    )


@dataclass
class _TableGroup:
    """Bellows touching three-phase objects of one law: one interpolation for all of them."""

    index: NDArray[np.int64]
    table: ThreePhaseObject
    contact_m: FloatArray

    def force(self, x: FloatArray, v: FloatArray) -> FloatArray:
        return np.interp(x - self.contact_m, self.table._grid_m, self.table._table_n, left=0.0)


@dataclass
class _BalloonGroup:
    """Bellows of points that hold equal balloons: `Balloon.force` for all of them at once,
    the same operations on a (points, 5) array (each point's air couples its own five)."""

    index: NDArray[np.int64]
    balloon: Balloon

    def force(self, x: FloatArray, v: FloatArray) -> FloatArray:
        b = self.balloon
        R = b.radius_m
        delta = np.clip(x.reshape(-1, N_BELLOWS) - b.contact_m, 0.0, R)
        pushed = np.sum(math.pi * delta**2 * (3 * R - delta) / 3, axis=1)
        p0 = P_ATM_PA + b.inflation_pa
        v0 = b.volume_m3
        c_m = b.compliance_v0_per_p0 * v0 / p0
        y = _gas_spring_root(p0, v0 - pushed, c_m, p0 * pushed)
        y_knee = b.bulge_limit_v0 * p0 / b.compliance_v0_per_p0
        if (y > y_knee).any():
            c_k = b.stiff_compliance_v0_per_p0 * v0 / p0
            shift = (c_m - c_k) * y_knee
            stiff = _gas_spring_root(p0, v0 - pushed + shift, c_k, p0 * (pushed - shift))
            y = np.where(y > y_knee, stiff, y)
        area = np.minimum(math.pi * (2 * R * delta - delta**2), PAD_AREA_M2)
        loading = 1.0 + b.hysteresis * np.tanh(v.reshape(-1, N_BELLOWS) / 1e-3)
        return ((b.inflation_pa + y)[:, None] * area * loading).reshape(-1)


def _gas_spring_root(p0: float, gas_m3: FloatArray, c: float, q: FloatArray) -> FloatArray:
    """`Balloon._gas_spring_root` over an array of points."""
    b = gas_m3 + c * p0
    return np.asarray(2 * q / (b + np.sqrt(b * b + 4 * c * q)))


@dataclass
class _PointGroup:
    """Bellows of coupled objects (the balloon): each point's object on its own five."""

    index: NDArray[np.int64]
    objects: list[ContactObject]

    def force(self, x: FloatArray, v: FloatArray) -> FloatArray:
        out = np.empty_like(x)
        for k, obj in enumerate(self.objects):
            part = slice(N_BELLOWS * k, N_BELLOWS * (k + 1))
            out[part] = obj.force(x[part], v[part])
        return out


def _bellows(points: list[int]) -> NDArray[np.int64]:
    return np.concatenate([np.arange(N_BELLOWS * j, N_BELLOWS * (j + 1)) for j in points])


def _object_groups(rigs: list[SimulatedRig]) -> list[_TableGroup | _BalloonGroup | _PointGroup]:
    """Three-phase objects of equal law share one interpolation, equal balloons one evaluation;
    others go point by point."""
    tables: list[tuple[ThreePhaseObject, list[int]]] = []
    balloons: dict[Balloon, list[int]] = {}
    others: list[int] = []
    for j, rig in enumerate(rigs):
        obj = rig.object
        if isinstance(obj, NoObject):
            continue
        if isinstance(obj, Balloon):
            balloons.setdefault(obj, []).append(j)
        elif isinstance(obj, ThreePhaseObject):
            match = next((points for table, points in tables if table.params == obj.params), None)
            if match is None:
                tables.append((obj, [j]))
            else:
                match.append(j)
        else:
            others.append(j)
    groups: list[_TableGroup | _BalloonGroup | _PointGroup] = []
    for table, points in tables:
        contact = np.concatenate([_contact_of(rigs[j].object) for j in points])
        groups.append(_TableGroup(_bellows(points), table, contact))
    for balloon, points in balloons.items():
        groups.append(_BalloonGroup(_bellows(points), balloon))
    if others:
        groups.append(_PointGroup(_bellows(others), [rigs[j].object for j in others]))
    return groups


def _contact_of(obj: ContactObject) -> FloatArray:
    assert isinstance(obj, ThreePhaseObject)
    return np.broadcast_to(np.asarray(obj.contact_m, dtype=np.float64), (N_BELLOWS,))
