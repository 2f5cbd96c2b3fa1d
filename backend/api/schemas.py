"""Request and response bodies of the API that are not tables (validated once, with Field limits).

Every float refuses NaN and infinity and every number is bounded; every text is bounded and
must be storable (valid Unicode without lone surrogates or NUL); unknown keys are refused, so a
typo in a field name is a 422 that names it rather than a silently ignored setting.
"""

from __future__ import annotations

import re
from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field

from controller.trajectory import MAX_FREQUENCY_HZ, MAX_STROKE_M

Mode = Literal["fasting", "postprandial", "custom"]
_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False)
#: Largest time accepted in a query (s): longer than any run (duration_s <= 3600).
MAX_TIME_S = 1e6
MAX_ID = 2**63 - 1


def storable_text(value: str) -> str:
    """Refuse text SQLite and JSON cannot carry: lone surrogates ("\\ud800") and NUL."""
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise ValueError("text must be valid Unicode (no lone surrogates)") from None
    if "\x00" in value:
        raise ValueError("text must not contain NUL characters")
    return value


Text = Annotated[str, AfterValidator(storable_text)]


def iso_only(value: Any) -> Any:
    """Refuse a bare number where a date-time is documented (pydantic would read it as Unix
    time, which the OpenAPI `date-time` format does not allow)."""
    if not isinstance(value, str) or re.fullmatch(r"\s*[-+]?[\d.eE+-]+\s*", value):
        raise ValueError("an ISO 8601 date-time is needed, e.g. 2026-01-31T12:00:00Z")
    return value


IsoDatetime = Annotated[datetime, BeforeValidator(iso_only)]


class AdmittanceIn(BaseModel):
    """Admittance of a new run; a missing gain keeps its default."""

    model_config = _STRICT
    enabled: bool | None = None
    mass_kg: float | None = Field(None, gt=0, le=1e4)
    damping_n_s_per_m: float | None = Field(None, ge=0, le=1e6)
    stiffness_n_per_m: float | None = Field(None, gt=0, le=1e7)
    force_setpoint_n: float | None = Field(None, ge=-100, le=100)


class TrajectoryIn(BaseModel):
    """Overrides of the custom mode's wave (give amplitude_mm or amplitude_m, not both)."""

    model_config = _STRICT
    amplitude_mm: float | None = Field(None, gt=0, le=MAX_STROKE_M * 1e3)
    amplitude_m: float | None = Field(None, gt=0, le=MAX_STROKE_M)
    frequency_hz: float | None = Field(None, gt=0, le=MAX_FREQUENCY_HZ)
    amplitude_scale: list[Annotated[float, Field(ge=0, le=10)]] | None = Field(
        None, min_length=5, max_length=5
    )
    phase_rad: list[Annotated[float, Field(ge=0, le=7)]] | None = Field(
        None, min_length=5, max_length=5, description="lags in [0, 2π) rad"
    )
    asymmetric_bellow: int | None = Field(None, ge=0, le=4)


class RunCreate(BaseModel):
    """POST /api/runs. object: one of OBJECT_NAMES or "calibration:<id>"."""

    model_config = _STRICT
    name: Text = Field("", max_length=200)
    operator: Text = Field("", max_length=200)
    notes: Text = Field("", max_length=10_000)
    object: Text = Field("gelatin-round", min_length=1, max_length=200)
    mode: Mode = "custom"
    duration_s: float = Field(60.0, gt=0, le=3600)
    realtime: bool = True
    rate_hz: float | None = Field(None, gt=0, le=1000, description="default: the service's")
    seed: int | None = Field(None, ge=0, le=2**31 - 1)
    admittance: AdmittanceIn | None = None
    trajectory: TrajectoryIn | None = None


class AdmittanceUpdate(BaseModel):
    """PUT /api/runs/{id}/admittance: new gains, ramped over ramp_s (default the run's)."""

    model_config = _STRICT
    mass_kg: float = Field(gt=0, le=1e4)
    damping_n_s_per_m: float = Field(ge=0, le=1e6)
    stiffness_n_per_m: float = Field(gt=0, le=1e7)
    force_setpoint_n: float = Field(0.0, ge=-100, le=100)
    enabled: bool | None = None
    ramp_s: float | None = Field(None, ge=0, le=60)


class ModeUpdate(BaseModel):
    """PUT /api/runs/{id}/mode: switch the live run's trajectory (and admittance default)."""

    model_config = _STRICT
    mode: Mode
    trajectory: TrajectoryIn | None = None
    admittance_enabled: bool | None = None


class CalibrationFromRun(BaseModel):
    """POST /api/calibrations (JSON): fit a run's loading samples. contact_m: x_c per bellow (m),
    one value for all, or omitted (estimated from the force onset)."""

    model_config = _STRICT
    name: Text = Field(min_length=1, max_length=200)
    run_id: int = Field(ge=1, le=MAX_ID)
    contact_m: (
        Annotated[float, Field(ge=0, le=0.1)] | list[Annotated[float, Field(ge=0, le=0.1)]] | None
    ) = None


class StatusPublic(BaseModel):
    state: str
    worker_alive: bool
    worker_pid: int | None
    worker_restarts: int
    live_run_id: int | None
    rig: dict[str, Any] | None
    loop: dict[str, Any]
    viser_url: str | None
    settings: dict[str, Any]
    stream_clients: int
    writer: dict[str, Any]


class CompareMetric(BaseModel):
    a: float | None
    b: float | None
    change_pct: float | None


class ComparePublic(BaseModel):
    a: int
    b: int
    baseline: int
    force_threshold_n: float
    metrics: dict[str, CompareMetric]


class SamplesPublic(BaseModel):
    run_id: int
    n: int
    every: int
    step: list[int]
    t_s: list[float]
    ref_m: list[list[float]]
    admit_ref_m: list[list[float]]
    disp_m: list[list[float]]
    vel_m_s: list[list[float]]
    force_n: list[list[float]]
    pressure_cmd_pa: list[list[float]]
    pressure_pa: list[list[float]]
