"""The one resolver: defaults + the service's settings + a request → RunConfig.

Used by the service (POST /api/runs) and the CLI (`antrum simulate`) alike. Order, each layer
over the one before: RunConfig's defaults (the loop's own), the service's settings (rig, rate,
limits, seed, the delay the controller assumes, the lab's suspension policy), the mode's preset
(its wave, whether admittance is on), then the request. Stored calibrations and rig profiles
are looked up and *copied in*, so the stored RunConfig alone rebuilds the run; so are a
protocol's steps (a preset, a stored protocol or inline: backend.runconfig.protocol). Raises
ValueError with the field's path.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Protocol

from pydantic import ValidationError

from backend.runconfig.model import LOOP_BELLOW, MAX_DURATION_S, RunConfig
from backend.runconfig.protocol import ProtocolConfig, ProtocolSteps, WaveStep
from backend.runconfig.request import CALIBRATION_PREFIX, RunCreate, given
from controller.contact.model import ThreePhaseParams
from controller.identification.common import MIN_IDENTIFY_STEPS
from controller.identification.excitation import identification_wave
from controller.laws.admittance import AdmittanceGains
from controller.laws.design import DEFAULT_RATE_HZ
from controller.model.params import BellowParams
from controller.motion.protocol_presets import PRESET_NAMES, preset_protocol
from controller.motion.trajectory import (
    MODE_ADMITTANCE_DEFAULT,
    MOTILITY_FREQUENCY_HZ,
    Trajectory,
    Wave,
    preset,
)
from hardware.simulated.actuator import ValveOptions
from hardware.simulated.objects import OBJECT_NAMES
from hardware.simulated.rig import SimulationOptions
from loop.closed_loop import DEFAULT_FORCE_LIMIT_N


@dataclass(frozen=True)
class ServiceDefaults:
    """What the service's settings put under every request (SI units)."""

    rig: str = "sim"
    rate_hz: float = DEFAULT_RATE_HZ
    force_limit_n: float = DEFAULT_FORCE_LIMIT_N
    pressure_min_pa: float = LOOP_BELLOW.pressure_min_pa
    pressure_max_pa: float = LOOP_BELLOW.pressure_max_pa
    seed: int = 1
    control_delay_s: float | None = None
    #: The lab's suspension policy: the fields of SuspensionConfig it sets (a request's own
    #: fields go over them, SuspensionConfig's defaults under them).
    suspension: dict[str, Any] = field(default_factory=dict)


class Lookups(Protocol):
    """Stored things a request may name (the service reads the database; the CLI has none)."""

    def calibration(self, calibration_id: int) -> tuple[dict[str, Any], list[float]] | None: ...

    def profile(self, profile_id: int) -> tuple[BellowParams, ...] | None: ...

    def protocol(self, protocol_id: int) -> tuple[ProtocolSteps, int] | None:
        """A stored protocol's steps and version."""
        ...


class NoLookups:
    """Nothing stored: a calibration or profile id is refused with that reason."""

    def calibration(self, calibration_id: int) -> tuple[dict[str, Any], list[float]] | None:
        return None

    def profile(self, profile_id: int) -> tuple[BellowParams, ...] | None:
        return None

    def protocol(self, protocol_id: int) -> tuple[ProtocolSteps, int] | None:
        return None


def wave_of(mode: str, overrides: dict[str, Any], rate_hz: float) -> Wave:
    """The mode's wave with the custom overrides applied (custom only)."""
    if mode == "identify":
        if overrides:
            raise ValueError("trajectory: the identification wave takes no overrides")
        return identification_wave(LOOP_BELLOW, rate_hz)
    base = preset(mode)
    if not overrides:
        return base
    if mode != "custom":
        raise ValueError(f"trajectory: overrides apply to mode 'custom' only, not {mode!r}")
    if "amplitude_mm" in overrides and "amplitude_m" in overrides:
        raise ValueError("trajectory: give amplitude_mm or amplitude_m, not both")
    values = dict(overrides)
    if "amplitude_mm" in values:
        values["amplitude_m"] = values.pop("amplitude_mm") * 1e-3
    try:
        return dataclasses.replace(base, **values)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"trajectory: {exc}") from exc


def object_of(name: str, lookups: Lookups) -> dict[str, Any]:
    if name in OBJECT_NAMES:
        return {"kind": "preset", "name": name}
    if name.startswith(CALIBRATION_PREFIX):
        ident = name[len(CALIBRATION_PREFIX) :]
        valid = ident.isascii() and ident.isdigit() and len(ident) <= 15
        found = lookups.calibration(int(ident)) if valid else None
        if found is None:
            raise ValueError(
                f"object: no calibration with id {ident[:40]!r} (see GET /api/calibrations)"
            )
        params, contact = found
        return {
            "kind": "calibration",
            "calibration_id": int(ident),
            "params": ThreePhaseParams.from_dict(params),
            "contact_m": tuple(contact),
        }
    raise ValueError(
        f"object: unknown object {name[:60]!r}; use one of {', '.join(OBJECT_NAMES)} or "
        "'calibration:<id>'"
    )


def _profile(
    profile_id: int | None, lookups: Lookups, where: str
) -> tuple[BellowParams, ...] | None:
    if profile_id is None:
        return None
    models = lookups.profile(profile_id)
    if models is None:
        raise ValueError(f"{where}.profile_id: no rig profile with id {profile_id}")
    return models


def _options(overrides: dict[str, Any]) -> SimulationOptions:
    values = dict(overrides)
    valve = values.pop("valve", None)
    if valve is not None:
        values["valve"] = ValveOptions(**{**dataclasses.asdict(ValveOptions()), **valve})
    try:
        return dataclasses.replace(SimulationOptions(), **values)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"simulation.options: {exc}") from exc


def _gains(overrides: dict[str, Any]) -> AdmittanceGains:
    try:
        return AdmittanceGains(**overrides)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"admittance: {exc}") from exc


def protocol_of(request: RunCreate, lookups: Lookups) -> ProtocolConfig | None:
    """The protocol a request names (None: it names none), its steps copied in."""
    ref = request.protocol
    if ref is None:
        if request.mode == "protocol":
            raise ValueError("protocol: mode 'protocol' needs a protocol (a preset, an id, steps)")
        return None
    asked = request.model_fields_set
    if "mode" in asked and request.mode != "protocol":
        raise ValueError(
            f"mode: a protocol run's steps set its motion; leave mode out (not {request.mode!r})"
        )
    for name in ("duration_s", "trajectory"):
        if name in asked:
            raise ValueError(f"{name}: a protocol run's steps set it; leave {name} out")
    if isinstance(ref, ProtocolSteps):
        return ProtocolConfig(**ref.model_dump())
    if isinstance(ref, str):
        if ref not in PRESET_NAMES:
            raise ValueError(
                f"protocol: no preset {ref[:60]!r}; presets: {', '.join(PRESET_NAMES)} "
                "(or a stored protocol's id, GET /api/protocols)"
            )
        steps = ProtocolSteps.of(preset_protocol(ref))
        return ProtocolConfig(**steps.model_dump(), preset=ref)
    found = lookups.protocol(ref)
    if found is None:
        raise ValueError(f"protocol: no stored protocol with id {ref} (see GET /api/protocols)")
    stored, version = found
    return ProtocolConfig(**stored.model_dump(), protocol_id=ref, version=version)


def check_protocol(protocol: ProtocolSteps, rate_hz: float) -> float:
    """The duration (s) a run of the protocol is bounded by at rate_hz, after the checks the
    steps' own validation cannot make (the rate's, the longest run)."""
    run_protocol = protocol.run_protocol()
    try:
        run_protocol.check_for_rate(rate_hz)
    except ValueError as exc:
        raise ValueError(f"protocol.{exc}") from None
    duration_s = run_protocol.longest_steps(rate_hz) / rate_hz
    if duration_s > MAX_DURATION_S:
        raise ValueError(
            f"protocol.steps: the protocol may last {duration_s / 3600:.2f} h (holds at their "
            f"timeout_s), beyond a run's {MAX_DURATION_S / 3600:g} h: shorten it or split it"
        )
    return duration_s


def resolve(request: RunCreate, defaults: ServiceDefaults, lookups: Lookups) -> RunConfig:
    """The RunConfig of a request (module docstring)."""
    rate = request.rate_hz or defaults.rate_hz
    protocol = protocol_of(request, lookups)
    mode = "protocol" if protocol is not None else request.mode
    admittance = given(request.admittance)
    enabled = admittance.pop("enabled", None)
    if protocol is not None and protocol.steps[0].admittance is not None:
        enabled = protocol.steps[0].admittance
    if enabled is None:
        enabled = MODE_ADMITTANCE_DEFAULT.get(mode, mode in ("custom", "protocol"))
    duration_s = request.duration_s
    trajectory = None
    if protocol is not None:
        duration_s = check_protocol(protocol, rate)
        # Held before step 0 is entered (before the first step); its period is the whole-run
        # metrics' cycle: the first wave's, else a motility period.
        first = next((s for s in protocol.steps if isinstance(s, WaveStep)), None)
        frequency_hz = MOTILITY_FREQUENCY_HZ if first is None else first.frequency_hz
        trajectory = Trajectory(frequency_hz=frequency_hz, name="protocol")
    controller = given(request.controller)
    simulation = given(request.simulation)
    seed = simulation.get("seed", request.seed if request.seed is not None else defaults.seed)
    assumed = controller.get("assumed_delay_s", defaults.control_delay_s)
    controller_profile = controller.get("profile_id")
    sim_profile = simulation.get("profile_id")
    data = {
        "mode": mode,
        "trajectory": trajectory or wave_of(request.mode, given(request.trajectory), rate),
        "admittance": {"enabled": enabled, "gains": _gains(admittance)},
        "controller": {
            **{k: v for k, v in controller.items() if k != "assumed_delay_s"},
            "assumed_delay_s": assumed,
            "model": _profile(controller_profile, lookups, "controller"),
        },
        "rate_hz": rate,
        "duration_s": duration_s,
        "realtime": request.realtime,
        "object": object_of(request.object, lookups),
        "limits": {
            "force_limit_n": defaults.force_limit_n,
            "pressure_min_pa": defaults.pressure_min_pa,
            "pressure_max_pa": defaults.pressure_max_pa,
        },
        "rig": defaults.rig,
        "simulation": {
            "seed": seed,
            "options": _options(simulation.get("options", {})),
            "profile_id": sim_profile,
            "models": _profile(sim_profile, lookups, "simulation"),
            "faults": simulation.get("faults", ()),
        },
        "protocol": protocol,
        # the lab's policy, then the protocol's own, then the run's
        "suspension": {
            **defaults.suspension,
            **((protocol.suspension if protocol is not None else None) or {}),
            **given(request.suspension),
        },
    }
    try:
        config = RunConfig.model_validate(data)
    except ValidationError as exc:
        raise ValueError(readable(exc)) from None
    _check_identifiable(config)
    return config


def _check_identifiable(config: RunConfig) -> None:
    """Refuse an identify run too short to be identified, before it runs (not after)."""
    if config.mode != "identify" or config.n_steps >= MIN_IDENTIFY_STEPS:
        return
    least_s = math.ceil(MIN_IDENTIFY_STEPS / config.rate_hz)
    raise ValueError(
        f"duration_s: an identify run needs at least {MIN_IDENTIFY_STEPS} control steps to be "
        f"identified, and {config.duration_s:g} s at {config.rate_hz:g} Hz is {config.n_steps}: "
        f"run it for at least {least_s} s at {config.rate_hz:g} Hz (best: 60 s at 100 Hz)"
    )


def readable(exc: ValidationError) -> str:
    """A pydantic error as one line per problem: `a.b.c: message`."""
    lines = []
    for err in exc.errors(include_url=False):
        where = ".".join(str(p) for p in err["loc"])
        lines.append(f"{where}: {err['msg']}" if where else err["msg"])
    return "; ".join(lines)
