"""What a client asks for: the run request, derived from the loop's own definitions.

Every section of a request is *partial*: a model whose fields are those of the dataclass the
loop runs on (AdmittanceGains, Trajectory, SimulationOptions, ValveOptions) or of RunConfig's
sections, each optional, so a missing field keeps its default and the names, types and defaults
cannot drift from the loop's. Values are checked when the resolver builds the RunConfig (by the
dataclasses' own validation), and a refusal names the field.

Every request body of the API takes JSON's types as its OpenAPI schema states them (REQUEST):
a number is a JSON number, not "60"; a boolean is true or false, not 0 or "yes"; an integer
is not true. pydantic's lax mode converted all of these, so the server accepted bodies its own
schema calls invalid.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
    create_model,
)

from backend.runconfig.model import (
    MAX_DURATION_S,
    MAX_ID,
    MAX_RATE_HZ,
    MIN_RATE_HZ,
    Mode,
    WeightsConfig,
)
from backend.runconfig.protocol import ProtocolSteps, protocol_refusal
from backend.runconfig.suspension import SuspensionConfig
from controller.laws.admittance import AdmittanceGains
from controller.motion.trajectory import MAX_STROKE_M, Trajectory
from hardware.simulated.actuator import ValveOptions
from hardware.simulated.faults import FAULT_KINDS, MAX_FAULT_S
from hardware.simulated.objects import OBJECT_NAMES
from hardware.simulated.rig import SimulationOptions

#: The configuration of every request model: unknown keys refused, no NaN or infinity, and
#: strict types (module docstring); a tuple field takes a JSON array (its items stay strict).
REQUEST = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, strict=True)


def storable_text(value: str) -> str:
    """Refuse text SQLite and JSON cannot carry: lone surrogates ("\\ud800") and NUL."""
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise ValueError("text must be valid Unicode (no lone surrogates)") from None
    if "\x00" in value:
        raise ValueError("text must not contain NUL characters")
    return value


#: Text without NUL, as the schema states it (lone surrogates a JSON Schema regex cannot name).
NO_NUL = r"^[^\x00]*$"
Text = Annotated[str, AfterValidator(storable_text), Field(json_schema_extra={"pattern": NO_NUL})]


def _whole(value: Any) -> Any:
    """A JSON number with no fraction as the integer it is: JSON Schema's integer includes 4.0,
    which strict mode's int refuses (true, "4" and 4.5 stay refused)."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


#: An integer field reads an integral JSON number (4.0) as the integer it is. It goes after the
#: field's bounds, Annotated[int, Field(ge=0), WHOLE]: put before them, it left an optional
#: field's bounds out of its JSON schema (written as pydantic's own "ge", which no client reads).
WHOLE = BeforeValidator(_whole)
Integer = Annotated[int, WHOLE]
Seed = Annotated[int, Field(ge=0, le=2**31 - 1), WHOLE]
RowId = Annotated[int, Field(ge=1, le=MAX_ID), WHOLE]
#: What a run's `object` may name: a preset, or a stored calibration as "calibration:<id>"
#: (backend.runconfig.resolve.object_of; whether that calibration exists is its check).
CALIBRATION_PREFIX = "calibration:"
OBJECT_PATTERN = f"^({'|'.join(OBJECT_NAMES)}|{CALIBRATION_PREFIX}[0-9]{{1,15}})$"


def partial(
    source: type[Any],
    name: str,
    *,
    skip: tuple[str, ...] = (),
    nested: dict[str, Any] | None = None,
) -> type[BaseModel]:
    """A pydantic model with every field of `source` (a dataclass or a pydantic model) optional
    and None by default; `nested` replaces a field's type (a partial of its own)."""
    nested = nested or {}
    if dataclasses.is_dataclass(source):
        hints = typing.get_type_hints(source)
        names = [f.name for f in dataclasses.fields(source) if f.init]
    else:  # a field keeps its bounds (Field(gt=0, le=1e12) is metadata beside the annotation)
        hints = {k: Annotated[(f.annotation, *f.metadata)] if f.metadata else f.annotation
                 for k, f in source.model_fields.items()}  # fmt: skip
        names = list(source.model_fields)
    fields: dict[str, Any] = {}
    for field_name in names:
        if field_name in skip:
            continue
        kind = nested.get(field_name, hints[field_name])
        fields[field_name] = (_from_json(kind | None), None)
    doc = f"Overrides of {source.__name__}: every field optional (missing keeps its default)."
    return create_model(name, __config__=REQUEST, __doc__=doc, **fields)


def _from_json(kind: Any) -> Any:
    """`kind` (optional) as a field of a strict model that JSON fills: an int an Integer, a
    tuple (`tuple[float, ...]`) from a JSON array with strict items (strict mode takes only a
    tuple)."""
    args = [a for a in typing.get_args(kind) if a is not type(None)]
    if args == [int]:
        return Integer | None
    if len(args) == 1 and typing.get_origin(args[0]) is tuple:
        items = [a if a is Ellipsis else Annotated[a, Strict()] for a in typing.get_args(args[0])]
        return Annotated[tuple[tuple(items)] | None, Field(strict=False)]  # type: ignore[misc]
    return kind


GainsIn = partial(AdmittanceGains, "GainsIn")
SuspensionIn = partial(SuspensionConfig, "SuspensionIn")
ValveIn = partial(ValveOptions, "ValveIn")
OptionsIn = partial(SimulationOptions, "SimulationOptionsIn", nested={"valve": ValveIn})
WeightsIn = partial(WeightsConfig, "WeightsIn")
TrajectoryOverrides = partial(Trajectory, "TrajectoryOverrides", skip=("name", "kind"))


class AdmittanceIn(GainsIn):  # type: ignore[misc, valid-type]
    """Admittance of a new run: on or off (None: the mode's default) and gain overrides."""

    enabled: bool | None = None


#: The run page's words for its admittance choice, as the `enabled` each means.
ADMITTANCE_WORDS = {"on": True, "off": False}
AdmittanceWord = Literal[tuple(ADMITTANCE_WORDS)]  # type: ignore[valid-type]


def admittance_words(value: Any) -> Any:
    """A request's `admittance`: "on" or "off" (the run page's words) as {"enabled": true} or
    {"enabled": false}; any other value that is not an object is refused naming what is
    accepted (pydantic said only "a valid dictionary or instance of AdmittanceIn")."""
    if isinstance(value, str) and value in ADMITTANCE_WORDS:
        return {"enabled": ADMITTANCE_WORDS[value]}
    if value is None or isinstance(value, dict | BaseModel):
        return value
    fields = ", ".join(AdmittanceIn.model_fields)
    raise ValueError(
        'expected "on", "off" or an object like {"enabled": false, "mass_kg": 8.0} '
        f"(its fields, each optional: {fields})"
    )


class TrajectoryIn(TrajectoryOverrides):  # type: ignore[misc, valid-type]
    """Overrides of the custom mode's wave; amplitude_mm is amplitude_m in millimetres (give
    one of them, not both)."""

    amplitude_mm: float | None = Field(None, gt=0, le=MAX_STROKE_M * 1e3)


class ControllerIn(BaseModel):
    """The inner loop: law, weight overrides, the delay it assumes (s; default: what the rig
    declares, or the service's ANTRUM_CONTROL_DELAY_S), and a rig profile as its model."""

    model_config = REQUEST
    law: str | None = None
    weights: WeightsIn | None = None  # type: ignore[valid-type]
    assumed_delay_s: float | None = Field(None, ge=0, le=1.0)
    velocity_filter_s: float | None = Field(None, ge=0, le=1.0)
    profile_id: RowId | None = None


class FaultIn(BaseModel):
    """A fault of the simulated rig on its clock (s): the link lost, a bellow's force sensor
    reading NaN, or the supply line lost (hardware.simulated.faults)."""

    model_config = REQUEST
    kind: Literal[FAULT_KINDS]  # type: ignore[valid-type]
    at_s: float = Field(ge=0, le=MAX_FAULT_S)
    duration_s: float = Field(ge=0, le=MAX_FAULT_S)
    bellow: Annotated[int, Field(ge=0, le=4), WHOLE] = 0


class SimulationIn(BaseModel):
    """The simulated rig: seed, option overrides, a rig profile for it to play, and faults
    scheduled on its clock (to test suspensions without hardware)."""

    model_config = REQUEST
    seed: Seed | None = None
    options: OptionsIn | None = None  # type: ignore[valid-type]
    profile_id: RowId | None = None
    faults: list[FaultIn] | None = Field(None, max_length=100)


def inline_protocol(value: Any) -> Any:
    """A request's inline protocol (an object) validated on its own, so a refusal names the
    step and field ("steps.2.wave: amplitude_m must be ...") rather than every member of the
    union it failed; an id or a preset's name passes through."""
    if isinstance(value, bool) or not isinstance(value, int | str | dict | ProtocolSteps):
        raise ValueError(
            "expected a stored protocol's id, a preset's name or an object {name, steps, notes}"
        )
    if not isinstance(value, dict):
        return value
    try:
        return ProtocolSteps.model_validate(value)
    except ValidationError as exc:
        raise ValueError(protocol_refusal(exc)) from None


#: A request's `protocol`: a stored id, a preset's name, or the steps inline.
ProtocolRef = Annotated[
    RowId | Annotated[str, Field(min_length=1, max_length=200)] | ProtocolSteps,
    BeforeValidator(inline_protocol),
]


class RunCreate(BaseModel):
    """POST /api/runs. object: a preset name or "calibration:<id>"; seed: the simulated rig's
    (the same as simulation.seed); every section optional."""

    model_config = REQUEST
    name: Text = Field("", max_length=200)
    operator: Text = Field("", max_length=200)
    notes: Text = Field("", max_length=10_000)
    object: Text = Field(
        "gelatin-round", min_length=1, max_length=200, json_schema_extra={"pattern": OBJECT_PATTERN}
    )
    mode: Mode = "custom"
    duration_s: float = Field(60.0, gt=0, le=MAX_DURATION_S)
    realtime: bool = True
    rate_hz: float | None = Field(
        None, ge=MIN_RATE_HZ, le=MAX_RATE_HZ, description="default: the service's"
    )
    seed: Seed | None = None
    admittance: Annotated[
        AdmittanceIn | None,
        BeforeValidator(
            admittance_words, json_schema_input_type=AdmittanceIn | AdmittanceWord | None
        ),
        Field(description='"on" or "off" (the run page\'s words), or an object: gains and enabled'),
    ] = None
    trajectory: TrajectoryIn | None = None
    controller: ControllerIn | None = None
    simulation: SimulationIn | None = None
    suspension: SuspensionIn | None = Field(  # type: ignore[valid-type]
        None, description="when a transient holds the rig safe and how the run resumes"
    )
    protocol: ProtocolRef | None = Field(
        None,
        description="a protocol to run (mode becomes 'protocol', its steps set the motion "
        "and the duration): a stored protocol's id, a preset's name (GET /api/protocols), or "
        "the protocol inline {name, steps, notes}",
    )


def given(model: BaseModel | None) -> dict[str, Any]:
    """The fields a partial section sets (nested sections too), as plain values."""
    return {} if model is None else model.model_dump(exclude_none=True)
