"""Resolve a run request into everything the worker needs and everything stored with the run.

Raises ValueError with a message naming the field for every domain check the request models
cannot express (unknown object or calibration, both amplitudes, gains above the rate's Nyquist
limit, an FT-SDRE design that is unstable at this rate).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from sqlmodel import Session

from backend.api.schemas import AdmittanceIn, RunCreate, TrajectoryIn
from backend.db import crud
from controller.admittance import AdmittanceGains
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


def resolve_gains(admittance: AdmittanceIn | None, rate_hz: float) -> AdmittanceGains:
    values = {} if admittance is None else admittance.model_dump(exclude_none=True)
    values.pop("enabled", None)
    gains = AdmittanceGains(**values)
    try:
        gains.validate_for_rate(rate_hz)
    except ValueError as exc:
        raise ValueError(f"admittance: {exc}") from exc
    return gains


def resolve_object(session: Session, name: str) -> dict[str, Any]:
    if name in OBJECT_NAMES:
        return {"kind": "preset", "name": name}
    if name.startswith(CALIBRATION_PREFIX):
        ident = name[len(CALIBRATION_PREFIX) :]
        cal = crud.get_calibration(session, calibration_id=int(ident)) if ident.isdigit() else None
        if cal is None or cal.params is None or cal.contact_m is None:
            raise ValueError(
                f"object: no calibration with id {ident!r} (see GET /api/calibrations)"
            )
        return {
            "kind": "three_phase",
            "params": cal.params,
            "contact_m": cal.contact_m,
            "name": name,
        }
    raise ValueError(
        f"object: unknown object {name!r}; use one of {', '.join(OBJECT_NAMES)} or "
        "'calibration:<id>'"
    )


def resolve_run(session: Session, body: RunCreate, limits: Limits) -> ResolvedRun:
    rate_hz = body.rate_hz or limits.rate_hz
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
