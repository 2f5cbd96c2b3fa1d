"""A run's protocol: the steps it plays, copied in, and where they came from.

A request names a protocol three ways (backend.runconfig.request.RunCreate.protocol): a preset
(controller.motion.protocol_presets), a stored protocol's id (the `protocol` table, versioned),
or the steps inline. Whichever it is, the resolver copies the steps into the RunConfig, so the
stored run alone replays it even after the stored protocol is changed or deleted.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from backend.runconfig.suspension import policy_fields
from controller.motion.protocol import HoldStep, IrregularStep, RunProtocol, WaveStep

_STRICT = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
#: The most steps a protocol may have (a day of sampling holds is a few dozen).
MAX_STEPS = 500
#: The names and notes a stored protocol and its steps may carry.
MAX_NAME = 200
MAX_NOTES = 10_000

StepConfig = Annotated[WaveStep | IrregularStep | HoldStep, Field(discriminator="kind")]


class ProtocolSteps(BaseModel):
    """A protocol as data: a name, its ordered steps (SI), notes, whether its durations are
    compressed from the physiology (a demonstration), and its own suspension policy (None:
    the lab's)."""

    model_config = _STRICT
    name: str = Field(min_length=1, max_length=MAX_NAME)
    steps: tuple[StepConfig, ...] = Field(min_length=1, max_length=MAX_STEPS)
    notes: str = Field("", max_length=MAX_NOTES)
    compressed: bool = False
    suspension: dict[str, Any] | None = Field(
        None,
        description="the protocol's suspension policy: fields of a run's `suspension` (over the "
        "lab's settings, under the run's own), e.g. a longer max_hold_s for hours of sampling",
    )

    @field_validator("suspension")
    @classmethod
    def _suspension(cls, value: dict[str, Any] | None) -> dict[str, Any] | None:
        """The fields given, each checked as a run's `suspension` field is."""
        if value is None:
            return None
        try:
            return policy_fields(value)
        except ValidationError as exc:
            raise ValueError(protocol_refusal(exc)) from None

    def run_protocol(self) -> RunProtocol:
        return RunProtocol(self.name, self.steps, self.notes, self.compressed)

    @classmethod
    def of(cls, protocol: RunProtocol) -> ProtocolSteps:
        return cls(
            name=protocol.name,
            steps=protocol.steps,
            notes=protocol.notes,
            compressed=protocol.compressed,
        )


class ProtocolConfig(ProtocolSteps):
    """The protocol of a run: its steps, and the preset or stored protocol (id, version) they
    were copied from (neither: given inline)."""

    preset: str | None = None
    protocol_id: int | None = Field(None, ge=1)
    version: int | None = Field(None, ge=1)

    @property
    def source(self) -> str:
        if self.preset is not None:
            return f"preset {self.preset}"
        if self.protocol_id is not None:
            return f"protocol {self.protocol_id} v{self.version}"
        return "inline"


def protocol_refusal(exc: ValidationError) -> str:
    """A protocol's validation errors as one sentence per problem, each naming its step and
    field ("steps.2.wave.amplitude_m: must be ..."), without the union's noise."""
    errors = exc.errors(include_url=False)
    # A failed step also fails the steps' min_length (pydantic counts the valid ones).
    errors = [e for e in errors if e["type"] != "too_short"] or errors
    problems = []
    for err in errors:
        where = ".".join(str(p) for p in err["loc"])
        words = str(err["msg"]).removeprefix("Value error, ")
        problems.append(f"{where}: {words}" if where else words)
    return "; ".join(problems)
