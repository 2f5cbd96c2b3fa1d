"""Resolve a run request into everything the worker needs and everything stored with the run.

Raises ValueError with a message naming the field for every domain check the request models
cannot express (unknown object or calibration, both amplitudes, gains above the rate's Nyquist
limit, an FT-SDRE design that is unstable at this rate).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, replace
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np
from sqlmodel import Session

from backend.api.schemas import AdmittanceIn, RunCreate, TrajectoryIn
from backend.db import crud
from controller.admittance import AdmittanceGains, zoh_matrices
from controller.loop_check import require_stable
from controller.params import BellowParams
from controller.trajectory import MAX_STROKE_M, MODE_ADMITTANCE_DEFAULT, Trajectory, preset
from hardware.closed_loop import LoopSettings
from hardware.simulated.objects import OBJECT_NAMES

CALIBRATION_PREFIX = "calibration:"


def software_version() -> str:
    try:
        return version("antrum")
    except PackageNotFoundError:
        return "unknown"


@dataclass(frozen=True)
class Limits:
    """Service-wide values every run inherits (from Settings)."""

    rate_hz: float
    force_limit_n: float
    pressure_min_pa: float
    pressure_max_pa: float
    rig: str
    seed: int
    sample_budget_steps: int = 3_600_000
    data_folder: Path | None = None  # where the database (and its journal) grow


@dataclass(frozen=True)
class ResolvedRun:
    settings: LoopSettings
    object_spec: dict[str, Any]
    seed: int
    realtime: bool
    config: dict[str, Any]


def resolve_trajectory(mode: str, overrides: TrajectoryIn | None) -> Trajectory:
    """The mode's preset wave with the custom overrides applied."""
    base = preset(mode)
    if overrides is None:
        return base
    values = overrides.model_dump(exclude_none=True)
    if not values:
        return base
    if mode != "custom":
        raise ValueError(f"trajectory: overrides apply to mode 'custom' only, not {mode!r}")
    if "amplitude_mm" in values and "amplitude_m" in values:
        raise ValueError("trajectory: give amplitude_mm or amplitude_m, not both")
    if "amplitude_mm" in values:
        values["amplitude_m"] = values.pop("amplitude_mm") * 1e-3
    try:
        return replace(base, **values)
    except ValueError as exc:
        raise ValueError(f"trajectory: {exc}") from exc


#: ρ(Φ) must be below 1 by at least this: an undamped filter's ρ = 1 rounds to either side.
STABILITY_MARGIN = 1e-9


def check_gains(gains: AdmittanceGains, rate_hz: float) -> None:
    """Raise ValueError unless the admittance filter is usable at rate_hz: ω_a below Nyquist
    (AdmittanceGains.validate_for_rate), and its exact ZOH discretisation s_{k+1} = Φ s_k + Γ u_k
    (controller.admittance.zoh_matrices) finite with spectral radius ρ(Φ) < 1, so a NaN or a
    growing reference can never come out of it. (The FT-SDRE inner loop and its sampled-loop
    check do not depend on these gains: it is checked once per run, in resolve_run.)"""
    gains.validate_for_rate(rate_hz)
    try:
        with np.errstate(all="raise"):
            phi, gamma = zoh_matrices(gains, 1.0 / rate_hz)
            radius = float(np.max(np.abs(np.linalg.eigvals(phi))))
    except (ArithmeticError, FloatingPointError, np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(
            f"the admittance filter cannot be discretised at {rate_hz:g} Hz with these gains "
            f"({type(exc).__name__}): choose mass_kg, damping_n_s_per_m and stiffness_n_per_m "
            "of ordinary magnitudes"
        ) from None
    if not (np.isfinite(phi).all() and np.isfinite(gamma).all() and np.isfinite(radius)):
        raise ValueError(
            f"the admittance filter's discretisation at {rate_hz:g} Hz is not finite with these "
            "gains: choose mass_kg, damping_n_s_per_m and stiffness_n_per_m of ordinary magnitudes"
        )
    if radius >= 1.0 - STABILITY_MARGIN:  # |e^{iωdt}| = 1 comes out as 1 ± 1e-16
        raise ValueError(
            f"the admittance filter is not stable at {rate_hz:g} Hz: spectral radius of its "
            f"discretisation {radius:.6g} >= 1 (damping_n_s_per_m must be > 0)"
        )


def resolve_gains(admittance: AdmittanceIn | None, rate_hz: float) -> AdmittanceGains:
    values = {} if admittance is None else admittance.model_dump(exclude_none=True)
    values.pop("enabled", None)
    try:
        gains = AdmittanceGains(**values)
        check_gains(gains, rate_hz)
    except (ValueError, ArithmeticError) as exc:
        raise ValueError(f"admittance: {exc}") from exc
    return gains


def resolve_object(session: Session, name: str) -> dict[str, Any]:
    if name in OBJECT_NAMES:
        return {"kind": "preset", "name": name}
    if name.startswith(CALIBRATION_PREFIX):
        ident = name[len(CALIBRATION_PREFIX) :]
        valid = ident.isascii() and ident.isdigit() and len(ident) <= 18  # SQLite INTEGER range
        cal = crud.get_calibration(session, calibration_id=int(ident)) if valid else None
        if cal is None or cal.params is None or cal.contact_m is None:
            raise ValueError(
                f"object: no calibration with id {ident[:40]!r} (see GET /api/calibrations)"
            )
        return {
            "kind": "three_phase",
            "params": cal.params,
            "contact_m": cal.contact_m,
            "name": name,
        }
    raise ValueError(
        f"object: unknown object {name[:60]!r}; use one of {', '.join(OBJECT_NAMES)} or "
        "'calibration:<id>'"
    )


#: Disk bytes per control step: 5 sample rows and their index entries (measured 502 B on SQLite
#: with random values), plus the journal's 36 float64 (288 B) should SQLite refuse writes for a
#: while; rounded up to leave room.
BYTES_PER_STEP = 1200


def check_run_size(steps: int, limits: Limits) -> None:
    """Raise ValueError when a run of `steps` control steps exceeds the sample budget or the
    free disk space where the database grows."""
    if steps > limits.sample_budget_steps:
        raise ValueError(
            f"duration_s x rate_hz = {steps} steps is above the sample budget of "
            f"{limits.sample_budget_steps} steps (ANTRUM_SAMPLE_BUDGET_STEPS): shorten the run "
            "or lower its rate"
        )
    if limits.data_folder is None:
        return
    free = shutil.disk_usage(limits.data_folder).free
    need = steps * BYTES_PER_STEP
    if need > free:
        raise ValueError(
            f"duration_s x rate_hz = {steps} steps needs about {need / 1e6:.0f} MB of disk, "
            f"only {free / 1e6:.0f} MB are free in {limits.data_folder}: free some space or "
            "shorten the run"
        )


def resolve_run(session: Session, body: RunCreate, limits: Limits) -> ResolvedRun:
    rate_hz = body.rate_hz or limits.rate_hz
    check_run_size(round(body.duration_s * rate_hz), limits)
    trajectory = resolve_trajectory(body.mode, body.trajectory)
    gains = resolve_gains(body.admittance, rate_hz)
    enabled = body.admittance.enabled if body.admittance is not None else None
    if enabled is None:
        enabled = MODE_ADMITTANCE_DEFAULT.get(body.mode, True)
    bellow = BellowParams(
        travel_max_m=MAX_STROKE_M,
        pressure_min_pa=limits.pressure_min_pa,
        pressure_max_pa=limits.pressure_max_pa,
    )
    settings = LoopSettings(
        rate_hz=rate_hz,
        duration_s=body.duration_s,
        trajectory=trajectory,
        admittance_enabled=enabled,
        gains=gains,
        bellow=bellow,
        force_limit_n=limits.force_limit_n,
    )
    # Check the sampled loop here so an unstable design is a 422 now, not a failed run later.
    require_stable(settings.controller_config(measured_pressure=False))
    object_spec = resolve_object(session, body.object)
    seed = limits.seed if body.seed is None else body.seed
    config = settings.to_dict()
    config.update(
        rig=limits.rig,
        object=body.object,
        object_spec=object_spec,
        mode=body.mode,
        seed=seed,
        realtime=body.realtime,
        software_version=software_version(),
    )
    return ResolvedRun(settings, object_spec, seed, body.realtime, config)
