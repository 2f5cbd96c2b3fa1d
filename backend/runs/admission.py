"""A run request checked for the service: the one resolver (backend.runconfig) with the stored
calibrations and profiles, and what a run must pass before it starts.

Raises ValueError with a message naming the field for every check the request models cannot
express (unknown object or calibration, gains the admittance filter cannot run at this rate, a
run too large for the budget or the disk, a sampled loop unstable at its delay).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np
from sqlmodel import Session

from backend.db import crud
from backend.db.protocols import get_protocol, protocol_steps
from backend.runconfig.build import loop_settings, simulated_rig
from backend.runconfig.model import LOOP_BELLOW, RunConfig
from backend.runconfig.protocol import ProtocolSteps
from backend.runconfig.request import RunCreate
from backend.runconfig.resolve import ServiceDefaults, resolve
from backend.settings import Settings
from controller.evaluation.loop_check import check_loop, require_stable
from controller.laws.admittance import AdmittanceGains, zoh_matrices
from controller.model.params import BellowParams


def software_version() -> str:
    try:
        return version("antrum")
    except PackageNotFoundError:
        return "unknown"


@dataclass(frozen=True)
class Limits:
    """What the service puts under every run: its settings' defaults (rig, rate, limits, seed,
    the delay the controller assumes) and the checks on a run's size."""

    defaults: ServiceDefaults
    sample_budget_steps: int = 3_600_000
    data_folder: Path | None = None  # where the database (and its journal) grow


def service_defaults(settings: Settings) -> ServiceDefaults:
    """What the service's settings put under every run request."""
    return ServiceDefaults(
        rig=settings.rig,
        rate_hz=settings.rate_hz,
        force_limit_n=settings.force_limit_n,
        pressure_min_pa=settings.pressure_min_pa,
        pressure_max_pa=settings.pressure_max_pa,
        seed=settings.seed,
        control_delay_s=settings.control_delay_s,
        suspension=dict(settings.suspension),
    )


class DatabaseLookups:
    """Stored calibrations, rig profiles and protocols a request may name, read from one
    session."""

    def __init__(self, session: Session) -> None:
        self.session = session

    def calibration(self, calibration_id: int) -> tuple[dict[str, Any], list[float]] | None:
        cal = crud.get_calibration(self.session, calibration_id=calibration_id)
        if cal is None or cal.params is None or cal.contact_m is None:
            return None
        return cal.params, list(cal.contact_m)

    def profile(self, profile_id: int) -> tuple[BellowParams, ...] | None:
        return crud.profile_models(self.session, profile_id=profile_id, design=LOOP_BELLOW)

    def protocol(self, protocol_id: int) -> tuple[ProtocolSteps, int] | None:
        row = get_protocol(self.session, protocol_id=protocol_id)
        return None if row is None else (protocol_steps(row), row.version)


#: ρ(Φ) must be below 1 by at least this: an undamped filter's ρ = 1 rounds to either side.
STABILITY_MARGIN = 1e-9


def check_gains(gains: AdmittanceGains, rate_hz: float) -> None:
    """Raise ValueError unless the admittance filter is usable at rate_hz: ω_a below Nyquist
    (AdmittanceGains.validate_for_rate), and its exact ZOH discretisation s_{k+1} = Φ s_k + Γ u_k
    (controller.laws.admittance.zoh_matrices) finite with spectral radius ρ(Φ) < 1, so a NaN or a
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


def pre_run_delay_s(config: RunConfig) -> tuple[bool, float]:
    """(pressure measured, declared delay in s) as the worker's rig will have them: the simulated
    rig's own declaration; for the serial rig the assumed delay (it declares its own when it
    connects, and the worker checks the loop again then)."""
    if config.rig == "sim":
        rig = simulated_rig(config)
        return rig.read().pressure_pa is not None, rig.declared_delay_s(1.0 / config.rate_hz)
    return False, config.controller.assumed_delay_s or 0.0


def resolve_run(session: Session, body: RunCreate, limits: Limits) -> RunConfig:
    """The RunConfig of a request, with every check a run must pass before it starts: the run's
    size against the budget and the disk, the admittance filter at the rate, and the sampled
    loop's stability at the delay it will have (a 422 now, not a failed run later)."""
    config = resolve(body, limits.defaults, DatabaseLookups(session))
    check_config(config, limits)
    return config


def check_config(config: RunConfig, limits: Limits) -> None:
    """Raise ValueError unless a resolved RunConfig may start (resolve_run's checks; a replay's
    configuration passes them again on this service)."""
    check_run_size(config.n_steps, limits)
    try:
        check_gains(config.admittance.gains, config.rate_hz)
    except ValueError as exc:
        raise ValueError(f"admittance: {exc}") from exc
    measured, delay_s = pre_run_delay_s(config)
    require_stable(loop_settings(config).controller_config(measured, delay_s))


def pre_run_check(config: RunConfig) -> dict[str, Any]:
    """The full pre-run check (spectral radius, delay and parameter margins) as stored with the
    run's `check` event."""
    measured, delay_s = pre_run_delay_s(config)
    report = check_loop(loop_settings(config).controller_config(measured, delay_s))
    return report.to_dict()
