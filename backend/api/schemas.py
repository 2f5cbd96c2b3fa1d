"""Request and response bodies of the API that are not tables (validated once, with Field limits).

Every float refuses NaN and infinity and every number is bounded; every text is bounded and
must be storable (valid Unicode without lone surrogates or NUL); unknown keys are refused, so a
typo in a field name is a 422 that names it rather than a silently ignored setting; and every
value has the JSON type its schema states (backend.runconfig.request.REQUEST).
"""

from __future__ import annotations

import re
from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, BeforeValidator, Field

from backend.runconfig.model import Mode
from backend.runconfig.request import REQUEST, GainsIn, RowId, Text, TrajectoryIn
from hardware.rig import N_BELLOWS

#: Largest time accepted in a query (s): longer than any run (RunConfig.MAX_DURATION_S).
MAX_TIME_S = 1e6
#: What str.isspace() counts as white space, every character listed: the OpenAPI pattern's \s
#: (ECMAScript's) is not Python's.
_WHITE = r"\t-\r\x1c-\x20\x85\xa0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000"
#: A name: Text (no NUL) with something besides white space in it.
NAMED = rf"^[^\x00]*[^\x00{_WHITE}][^\x00]*$"


def iso_only(value: Any) -> Any:
    """Refuse a bare number where a date-time is documented (pydantic would read it as Unix
    time, which the OpenAPI `date-time` format does not allow)."""
    if not isinstance(value, str) or re.fullmatch(r"\s*[-+]?[\d.eE+-]+\s*", value):
        raise ValueError("an ISO 8601 date-time is needed, e.g. 2026-01-31T12:00:00Z")
    return value


IsoDatetime = Annotated[datetime, BeforeValidator(iso_only)]


class StopRequest(BaseModel):
    """Who stops a run (optional): kept in the run's `stop` event and its reason."""

    model_config = REQUEST
    operator: Text = Field("", max_length=200)


class AdmittanceUpdate(GainsIn):  # type: ignore[misc, valid-type]
    """PUT /api/runs/{id}/admittance: new gains (a missing one takes its default), ramped over
    ramp_s (default the run's); enabled turns the law on or off (faded over the run's ramp)."""

    enabled: bool | None = None
    ramp_s: float | None = Field(None, ge=0, le=60)


class ModeUpdate(BaseModel):
    """PUT /api/runs/{id}/mode: switch the live run's trajectory (and admittance default)."""

    model_config = REQUEST
    mode: Mode
    trajectory: TrajectoryIn | None = None
    admittance_enabled: bool | None = None


class ReplayCreate(BaseModel):
    """POST /api/runs/{id}/replay: the new run's name, operator and notes (default: from the
    source); realtime paces it at its rate (to watch it), else it runs as fast as it can. The
    samples are the same either way."""

    model_config = REQUEST
    name: Text = Field("", max_length=200)
    operator: Text = Field("", max_length=200)
    notes: Text = Field("", max_length=10_000)
    realtime: bool = False


class ProfileCreate(BaseModel):
    """POST /api/profiles: identify a stored run (best one of mode `identify`) as a rig profile."""

    model_config = REQUEST
    run_id: RowId
    name: Text = Field("", max_length=200)
    notes: Text = Field("", max_length=10_000)


ContactM = Annotated[float, Field(ge=0, le=0.1)]
#: contact_m as a list: one value (for every bellow) or one per bellow, as
#: backend.twin.calibration.contact_list takes it (it refuses the others, naming contact_m).
ContactList = Annotated[
    list[ContactM],
    Field(
        min_length=1,
        max_length=N_BELLOWS,
        json_schema_extra={"anyOf": [{"maxItems": 1}, {"minItems": N_BELLOWS}]},
    ),
]


class CalibrationFromRun(BaseModel):
    """POST /api/calibrations (JSON): fit a run's loading samples. contact_m: x_c per bellow (m),
    one value for all, or omitted (estimated from the force onset)."""

    model_config = REQUEST
    name: Text = Field(min_length=1, max_length=200)
    run_id: RowId
    contact_m: ContactM | ContactList | None = None


class StatusPublic(BaseModel):
    """GET /api/status: the loop's state, the worker, the live run, the rig, the settings
    (without secrets), and the API's version (backend.api.public.API_VERSION)."""

    api_version: str = Field(description="major.minor: a client of another major may misread")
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
    """One metric of both runs (bellow average, SI) and the change from the baseline (%)."""

    a: float | None
    b: float | None
    baseline: float | None
    other: float | None
    change_pct: float | None


class CompareRun(BaseModel):
    """One column of a comparison: the run, its label (what differs), its kept window (s) and
    the cycles in it, its live changes (gains and mode events), why its metrics are missing."""

    id: int
    name: str
    status: str
    object: str
    label: str
    admittance_enabled: bool | None
    live_changes: list[dict[str, Any]]
    unavailable: str | None
    window_s: list[float] | None
    cycles: float | None


class ComparePublic(BaseModel):
    """GET /api/compare: the paper's Table 3/4 for two runs (backend.analysis.comparison).

    force_threshold_n (N) is the baseline's, over its kept window threshold_window_s; None when
    the baseline's metrics cannot be computed. paper: the paper's figures for its objects
    (applies false, with a note, when the pair is not admittance off -> on)."""

    a: int
    b: int
    step: int | None = Field(None, description="the protocol step compared (None: whole runs)")
    baseline: int
    other: int
    force_threshold_n: float | None
    hysteresis_n: float | None
    threshold_window_s: list[float] | None
    differs: list[str]
    runs: dict[Literal["baseline", "other"], CompareRun]
    metrics: dict[str, CompareMetric]
    paper: dict[str, Any] | None
    warnings: list[str]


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


def _someone(name: str) -> str:
    """The name without its surrounding white space; refused when nothing else is left
    (the rule the schema states as the pattern NAMED; Text has refused a NUL already)."""
    if re.fullmatch(NAMED, name) is None:
        raise ValueError("say who acknowledges: the name is empty")
    return name.strip()


AlarmKey = Annotated[str, Field(pattern=r"^(event|run):[1-9][0-9]{0,17}$", max_length=24)]


class AlarmAckIn(BaseModel):
    """POST /api/alarms/ack: the alarms to acknowledge ("event:<id>" or "run:<id>", from GET
    /api/alarms) and who acknowledges them."""

    model_config = REQUEST
    keys: list[AlarmKey] = Field(min_length=1, max_length=500)
    operator: Annotated[Text, AfterValidator(_someone)] = Field(
        max_length=200, json_schema_extra={"pattern": NAMED}
    )


class AlarmPublic(BaseModel):
    """One alarm: its key, kind (event kind, or the run's status), run, run time (s), message,
    when it was raised, and who acknowledged it when (None: not yet)."""

    key: str
    kind: str
    run_id: int | None
    t_s: float | None
    message: str
    at: datetime
    acked_by: str | None
    acked_at: datetime | None


class AlarmsPublic(BaseModel):
    data: list[AlarmPublic]
    active: int
