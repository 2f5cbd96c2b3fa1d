"""Request and response bodies of the API that are not tables (validated once, with Field limits).

Every float refuses NaN and infinity; unknown keys are refused, so a typo in a field name is a 422
that names it rather than a silently ignored setting.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from controller.trajectory import MAX_FREQUENCY_HZ, MAX_STROKE_M

Mode = Literal["fasting", "postprandial", "custom"]
_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False)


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
    amplitude_scale: list[float] | None = Field(None, min_length=5, max_length=5)
    phase_rad: list[float] | None = Field(None, min_length=5, max_length=5)
    asymmetric_bellow: int | None = Field(None, ge=0, le=4)


class RunCreate(BaseModel):
    """POST /api/runs. object: one of OBJECT_NAMES or "calibration:<id>"."""

    model_config = _STRICT
    name: str = Field("", max_length=200)
    operator: str = Field("", max_length=200)
    notes: str = Field("", max_length=10_000)
    object: str = Field("gelatin-round", min_length=1, max_length=200)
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
    name: str = Field(min_length=1, max_length=200)
    run_id: int
    contact_m: float | list[float] | None = None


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
    """A window of a run's samples (GET /api/runs/{id}/samples), SI units.

    kind "raw": one entry per stored step: `step`, `t_s` and each requested field as
    [n][5] (bellows 0..4); `next_cursor` is the step to ask for next when the window holds more.
    kind "envelope": one entry per bucket of `bucket_steps` steps: `step` (its first step),
    `t_s` / `t_end_s` (its first and last sample's time), `count` (samples in it) and `min` /
    `max` {field: [n][5]}, the extremes of the stored samples in it.
    """

    run_id: int
    kind: Literal["raw", "envelope"]
    n: int
    bucket_steps: int
    step: list[int]
    t_s: list[float]
    next_cursor: int | None = None
    t_end_s: list[float] | None = None
    count: list[int] | None = None
    min: dict[str, list[list[float]]] | None = None
    max: dict[str, list[list[float]]] | None = None
    ref_m: list[list[float]] | None = None
    admit_ref_m: list[list[float]] | None = None
    disp_m: list[list[float]] | None = None
    vel_m_s: list[list[float]] | None = None
    force_n: list[list[float]] | None = None
    pressure_cmd_pa: list[list[float]] | None = None
    pressure_pa: list[list[float]] | None = None
