"""The pre-run check: is the real sampled loop stable, and by how much (model.md §5).

The loop is linearised about a reference at rest at x₀ (free space, no force) over the travel.
Its lifted state holds everything that carries information from one control step to the next:

    X (the plant at t_k)  ·  the readings still in flight (a true delay of n_t whole periods)
    the controller's own state: the observer's prior ξ⁻ and the commands u_{k−n−1} … u_{k−1}
    (offset-free law), or the previous x, v̂ and the model pressure (paper law)

A true delay D_t = n_t T + δ_t is split into n_t whole periods on the sensor side and δ_t inside
the period on the command side (a command acts δ_t after the reading it answers); for a loop
that is time-invariant between steps the two are the same loop. The one-step map of the lifted
state is built by applying the linearised step of the real law (the same gains, tables and
predictor the controller runs) to each unit vector, and the loop is stable iff its spectral
radius is below one; the `cycle` horizon's gains repeat every period, so there the criterion is
the per-step spectral radius of the product of the maps over one period (Floquet).

Margins: the delay margin is the largest extra, unmodelled delay the loop tolerates, in seconds
(and periods, to compare with a rig's delay in samples), searched upward until the loop is
unstable or up to MAX_DELAY_MARGIN_S (a second: ten times what any link and sensor chain of the
rig adds, a tenth of the reference's period), then resolved to 0.05 period; the parameter
margin the largest fraction α (up to 0.5) such that all 16 corners of ±α on k (k0 and k2), c,
A_b and τ_p stay stable.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controller.evaluation.lifted_loop import LinearisedLoop, PlantVariation
from controller.laws.design import ControllerConfig, UnstableDesignError

FloatArray = NDArray[np.float64]

DISP_POINTS = 9
#: The delay margin is searched up to this much extra delay (s); beyond it: reported as such.
MAX_DELAY_MARGIN_S = 1.0
#: The first extra delay tried (periods), each next one twice the last (module docstring).
FIRST_DELAY_PROBE_PERIODS = 4.0
DELAY_RESOLUTION_PERIODS = 0.05
MAX_PARAMETER_FRACTION = 0.5
PARAMETER_TARGET = 0.3


def corners(fraction: float) -> list[PlantVariation]:
    """The 16 corners of ±fraction on the four parameters."""
    levels = (1.0 - fraction, 1.0 + fraction)
    return [PlantVariation(*c) for c in itertools.product(levels, repeat=4)]


@dataclass(frozen=True)
class LoopReport:
    """What the check found. spectral_radius: worst per-step radius over the travel at the
    design plant and the assumed delay (at worst_disp_m); delay_margin_s: the largest extra
    delay (s) that stays stable (inf beyond MAX_DELAY_MARGIN_S, 0 if none), and in periods;
    parameter_margin: the largest ±fraction of k, c, A_b, τ_p whose 16 corners stay stable;
    worst_corner_radius: the worst radius at ±30 %."""

    law: str
    rate_hz: float
    delay_s: float
    horizon: str
    spectral_radius: float
    worst_disp_m: float
    delay_margin_s: float | None = None
    parameter_margin: float | None = None
    worst_corner_radius: float | None = None

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    @property
    def delay_margin_periods(self) -> float | None:
        """delay_margin_s in control periods of this rate."""
        return None if self.delay_margin_s is None else self.delay_margin_s * self.rate_hz

    @property
    def robust_to_30_percent(self) -> bool | None:
        if self.worst_corner_radius is None:
            return None
        return self.worst_corner_radius < 1.0

    def to_dict(self) -> dict[str, float | str | bool | None]:
        return {
            "law": self.law,
            "rate_hz": self.rate_hz,
            "delay_s": self.delay_s,
            "horizon": self.horizon,
            "spectral_radius": self.spectral_radius,
            "worst_disp_m": self.worst_disp_m,
            "stable": self.stable,
            "delay_margin_s": self.delay_margin_s,
            "delay_margin_periods": self.delay_margin_periods,
            "parameter_margin": self.parameter_margin,
            "worst_corner_radius": self.worst_corner_radius,
            "robust_to_30_percent": self.robust_to_30_percent,
        }


def spectral_radii(
    loop: LinearisedLoop,
    *,
    variations: list[PlantVariation] | None = None,
    extra_delay_s: float = 0.0,
) -> FloatArray:
    """Per-step spectral radius at each (variation, x₀): shape (variations, points)."""
    variations = variations or [PlantVariation()]
    maps = loop.maps(variations, loop.config.delay_s + extra_delay_s)
    return _per_step_radius(maps).reshape(len(variations), loop.disp_m.size)


def _per_step_radius(maps: FloatArray) -> FloatArray:
    """ρ(M_{S−1} ⋯ M_0)^{1/S} for maps (S, batch, N, N), renormalised as the product grows."""
    steps = maps.shape[0]
    if steps == 1:
        return np.asarray(np.abs(np.linalg.eigvals(maps[0])).max(axis=-1))
    prod = np.broadcast_to(np.eye(maps.shape[-1]), maps.shape[1:]).copy()
    log_scale = np.zeros(maps.shape[1])
    for k in range(steps):
        prod = maps[k] @ prod
        norm = np.abs(prod).max(axis=(-2, -1))
        norm = np.where(norm > 0, norm, 1.0)
        prod /= norm[:, None, None]
        log_scale += np.log(norm)
    rho = np.abs(np.linalg.eigvals(prod)).max(axis=-1)
    with np.errstate(divide="ignore"):
        return np.asarray(np.exp((np.log(rho) + log_scale) / steps))


def _worst(loop: LinearisedLoop, **kwargs: Any) -> float:
    return float(spectral_radii(loop, **kwargs).max())


def delay_margin_s(loop: LinearisedLoop) -> float:
    """Largest extra delay (s) with a stable loop: extra delays of 4, 8, 16, … periods (and
    MAX_DELAY_MARGIN_S) tried until one is unstable, then bisection between it and the last
    stable one to DELAY_RESOLUTION_PERIODS. inf: stable at MAX_DELAY_MARGIN_S; 0: unstable
    without any. (An unstable window narrower than a probe's step would be missed: on this
    plant the radius grows with the delay past a few periods, model.md §5.)"""
    dt = loop.config.dt_s
    if _worst(loop, extra_delay_s=0.0) >= 1.0:
        return 0.0
    stable_s, probe_s = 0.0, min(FIRST_DELAY_PROBE_PERIODS * dt, MAX_DELAY_MARGIN_S)
    while _worst(loop, extra_delay_s=probe_s) < 1.0:
        if probe_s >= MAX_DELAY_MARGIN_S:
            return math.inf
        stable_s, probe_s = probe_s, min(2.0 * probe_s, MAX_DELAY_MARGIN_S)
    lo, hi = stable_s, probe_s
    while hi - lo > DELAY_RESOLUTION_PERIODS * dt:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _worst(loop, extra_delay_s=mid) < 1.0 else (lo, mid)
    return lo


def parameter_margin(loop: LinearisedLoop) -> float:
    """Largest ±fraction (to 0.01, at most MAX_PARAMETER_FRACTION) with all 16 corners stable."""

    def stable(fraction: float) -> bool:
        return _worst(loop, variations=corners(fraction)) < 1.0

    if stable(MAX_PARAMETER_FRACTION):
        return MAX_PARAMETER_FRACTION
    lo, hi = 0.0, MAX_PARAMETER_FRACTION
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return math.floor(lo * 100) / 100


def check_loop(config: ControllerConfig, *, margins: bool = True) -> LoopReport:
    """The report of the module docstring, over every bellow model of `config` (the worst
    radius, the smallest margins); margins=False gives the spectral radius only."""
    reports = [
        _check_model(replace(config, bellow=m, model=None), margins) for m in config.shared_model
    ]
    worst = max(reports, key=lambda r: r.spectral_radius)
    if not margins or not all(r.stable for r in reports):
        return replace(worst, delay_margin_s=None, parameter_margin=None, worst_corner_radius=None)
    return replace(
        worst,
        delay_margin_s=min(r.delay_margin_s or 0.0 for r in reports),
        parameter_margin=min(r.parameter_margin or 0.0 for r in reports),
        worst_corner_radius=max(r.worst_corner_radius or 0.0 for r in reports),
    )


def _check_model(config: ControllerConfig, margins: bool) -> LoopReport:
    b = config.bellow
    loop = LinearisedLoop(config, np.linspace(b.travel_min_m, b.travel_max_m, DISP_POINTS))
    rho = spectral_radii(loop)[0]
    worst = int(np.argmax(rho))
    report = LoopReport(
        law=config.law,
        rate_hz=config.rate_hz,
        delay_s=config.delay_s,
        horizon=config.weights.horizon,
        spectral_radius=float(rho[worst]),
        worst_disp_m=float(loop.disp_m[worst]),
    )
    if not margins or not report.stable:
        return report
    return replace(
        report,
        delay_margin_s=delay_margin_s(loop),
        parameter_margin=parameter_margin(loop),
        worst_corner_radius=_worst(loop, variations=corners(PARAMETER_TARGET)),
    )


def require_stable(config: ControllerConfig) -> LoopReport:
    """The spectral radius at the design plant and assumed delay; UnstableDesignError if ≥ 1."""
    report = check_loop(config, margins=False)
    if not report.stable:
        w = config.weights
        raise UnstableDesignError(
            f"the sampled loop of the {config.law} law is unstable at {config.rate_hz:g} Hz "
            f"with a {config.delay_s * 1e3:.1f} ms sensing-to-actuation delay: spectral radius "
            f"{report.spectral_radius:.3g} > 1 per step at x = {report.worst_disp_m * 1e3:.1f} "
            f"mm with Q = diag({w.Q[0, 0]:.3g}, {w.Q[1, 1]:.3g}), R = {w.R[0, 0]:.3g}; the "
            "gains are too high for this sampling period and delay: lower the position weight "
            "Q[0,0], raise R, raise the control rate, or use the offset-free law, which "
            "compensates a declared delay"
        )
    return report
