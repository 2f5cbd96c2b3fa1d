"""RunConfig: everything a run is made from, one typed, frozen and versioned value.

It is built from the same definitions the loop runs on (the controller's and the rig's frozen
dataclasses, validated by their own __post_init__), so the request models, the stored JSON and
the worker's input cannot drift apart: `RunConfig.model_validate(cfg.to_dict()) == cfg`, and the
OpenAPI shows the dataclasses' own fields and defaults. Every float refuses NaN and infinity and
every unknown key is refused with its name.

    version            the schema version of the stored JSON (migrations convert older rows)
    mode               fasting, postprandial, custom or identify
    trajectory         the wave (raised cosine, or the identification multisine)
    admittance         gains (M, D, K, F_d, dead zone), enabled, and the ramp of live changes
    controller         law, FT-SDRE weights, assumed delay, the per-bellow model of a profile
    rate_hz, duration_s, realtime
    object             a preset, or a stored calibration (its fit is copied in: replayable)
    limits             force limit and pressure limits
    rig                "sim" or "serial"
    simulation         the simulated rig: seed and every option (noise, delay, valves, …),
                       the rig profile it plays, if any, and faults scheduled on its clock
    suspension         when a transient holds the rig safe and the run resumes (or aborts)
    protocol           mode `protocol`: the steps the run goes through (backend.runconfig
                       .protocol), seeded by simulation.seed; trajectory is then only the
                       wave held before step 0 is entered (before the first control step) and
                       the period of the whole run's metrics (the first wave step's), and
                       duration_s the most the
                       protocol may last (holds until continue at their timeout)
"""

from __future__ import annotations

from typing import Annotated, Any, Final, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, model_validator

from backend.runconfig.protocol import ProtocolConfig
from backend.runconfig.suspension import SuspensionConfig
from controller.contact.model import ThreePhaseParams
from controller.identification.excitation import Multisine
from controller.laws.admittance import AdmittanceGains
from controller.laws.design import DEFAULT_RATE_HZ, LAWS
from controller.laws.horizon import HORIZONS
from controller.model.params import (
    DEFAULT_Q_POSITION_PER_M2,
    DEFAULT_Q_VELOCITY_S2_PER_M2,
    DEFAULT_TERMINAL_SCALE,
    BellowParams,
    SdreWeights,
    default_weights,
)
from controller.motion.trajectory import MAX_FREQUENCY_HZ, MODES, Trajectory
from hardware.rig import N_BELLOWS
from hardware.simulated.faults import ScheduledFault
from hardware.simulated.objects import OBJECT_NAMES
from hardware.simulated.rig import SimulationOptions
from loop.closed_loop import DEFAULT_FORCE_LIMIT_N

CONFIG_VERSION: Final = 1
#: Longest run a request may ask for (s): a fed-state digestion runs to 4.5 h.
MAX_DURATION_S = 6 * 3600.0
#: Highest control rate (Hz): the serial link carries about 260 cycles a second.
MAX_RATE_HZ = 1000.0
#: Lowest control rate a request may ask for (Hz): the Nyquist rate of the fastest wave a run
#: plays (controller.motion.trajectory.MAX_FREQUENCY_HZ). It also bounds a step at 1 s, i.e. the
#: simulated rig's 1 ms substeps at 1000 a step (a rate of 5e-324 Hz asked for 10^323 of them).
MIN_RATE_HZ = 2 * MAX_FREQUENCY_HZ
#: Row ids: positive and within SQLite's INTEGER (a bigger one is a 422, not an OverflowError).
MAX_ID = 2**63 - 1
#: A run's statuses (the `run` table's `status`), and those of a run not ended yet; here, the
#: lowest tier, so that a client reads them without the database's modules.
RUN_STATUSES = ("pending", "running", "completed", "stopped", "aborted", "failed", "interrupted")
LIVE_STATUSES = ("pending", "running")
#: The travel every loop runs with: one bellow may close the lumen (31.2 mm).
LOOP_BELLOW = BellowParams(travel_max_m=31.2e-3)

_STRICT = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
# The names come from their one source (the Literal is built from it, not restated).
Mode = Literal[(*MODES, "identify", "protocol")]  # type: ignore[valid-type]
Wave = Annotated[Trajectory | Multisine, Field(discriminator="kind")]
_WAVE = TypeAdapter(Wave)


def parse_wave(data: dict[str, Any]) -> Trajectory | Multisine:
    """A wave from its dict (its `kind` says which; a raised cosine when it has none)."""
    return _WAVE.validate_python({"kind": "raised_cosine", **data})


FiveFloats = tuple[float, float, float, float, float]


class AdmittanceConfig(BaseModel):
    """The admittance law of a run: gains, on or off, and the ramp of live changes (s)."""

    model_config = _STRICT
    enabled: bool = True
    gains: AdmittanceGains = Field(default_factory=AdmittanceGains)
    ramp_s: float = Field(1.0, ge=0, le=60)


class WeightsConfig(BaseModel):
    """The FT-SDRE cost: Q = diag(q_position, q_velocity) (m⁻², s²/m²), R (Pa⁻², None: the
    law's default), F_T = terminal_scale · Q, the horizon and its terminal pressure weight."""

    model_config = _STRICT
    q_position_per_m2: float = Field(DEFAULT_Q_POSITION_PER_M2, gt=0, le=1e12)
    q_velocity_s2_per_m2: float = Field(DEFAULT_Q_VELOCITY_S2_PER_M2, ge=0, le=1e12)
    r_per_pa2: float | None = Field(None, gt=0, le=1.0)
    terminal_scale: float = Field(DEFAULT_TERMINAL_SCALE, ge=0, le=1e6)
    horizon: Literal[HORIZONS] = "receding"  # type: ignore[valid-type]
    receding_horizon_s: float = Field(1.0, gt=0, le=3600)
    terminal_pressure_weight: float | None = Field(None, ge=0, le=1.0)

    def sdre(self, law: str) -> SdreWeights:
        """The weights as the controller takes them."""
        Q = np.diag([self.q_position_per_m2, self.q_velocity_s2_per_m2])
        R = default_weights(law).R if self.r_per_pa2 is None else np.array([[self.r_per_pa2]])
        return SdreWeights(
            Q=Q,
            R=R,
            F_T=self.terminal_scale * Q,
            horizon=self.horizon,
            receding_horizon_s=self.receding_horizon_s,
            terminal_pressure_weight=self.terminal_pressure_weight,
        )


class ControllerSettings(BaseModel):
    """The inner loop: law, weights, the delay it assumes (None: what the rig declares), the
    paper law's velocity filter, and a rig profile's per-bellow model (None: the design)."""

    model_config = _STRICT
    law: Literal[LAWS] = "offset-free"  # type: ignore[valid-type]
    weights: WeightsConfig = Field(default_factory=WeightsConfig)
    assumed_delay_s: float | None = Field(None, ge=0, le=1.0)
    velocity_filter_s: float = Field(0.02, ge=0, le=1.0)
    profile_id: int | None = Field(None, ge=1, le=MAX_ID)
    model: tuple[BellowParams, ...] | None = None

    @model_validator(mode="after")
    def _check(self) -> ControllerSettings:
        if self.model is not None and len(self.model) != N_BELLOWS:
            raise ValueError(f"model: one BellowParams per bellow ({N_BELLOWS})")
        return self


class PresetObject(BaseModel):
    """One of the simulated rig's preset objects."""

    model_config = _STRICT
    kind: Literal["preset"] = "preset"
    name: Literal[OBJECT_NAMES] = "gelatin-round"  # type: ignore[valid-type]


class CalibrationObject(BaseModel):
    """A stored three-phase calibration, copied into the run so it can be replayed even if the
    calibration is later deleted: its id, fit and contact points (m)."""

    model_config = _STRICT
    kind: Literal["calibration"] = "calibration"
    calibration_id: int = Field(ge=1, le=MAX_ID)
    params: ThreePhaseParams
    contact_m: FiveFloats

    @property
    def name(self) -> str:
        return f"calibration:{self.calibration_id}"


ObjectConfig = Annotated[PresetObject | CalibrationObject, Field(discriminator="kind")]


class LimitsConfig(BaseModel):
    """A reading above force_limit_n vents and aborts the run; commands stay inside the
    pressure limits (N, Pa)."""

    model_config = _STRICT
    force_limit_n: float = Field(DEFAULT_FORCE_LIMIT_N, gt=0, le=50)
    pressure_min_pa: float = Field(LOOP_BELLOW.pressure_min_pa, ge=-101_325, lt=0)
    pressure_max_pa: float = Field(LOOP_BELLOW.pressure_max_pa, gt=0, le=1e6)


class SimulationConfig(BaseModel):
    """The simulated rig: its seed, every option, the profile it plays (per-bellow models,
    None: the design perturbed by the seed), and faults scheduled on its clock
    (hardware.simulated.faults)."""

    model_config = _STRICT
    seed: int = Field(1, ge=0, le=2**31 - 1)
    options: SimulationOptions = Field(default_factory=SimulationOptions)
    profile_id: int | None = Field(None, ge=1, le=MAX_ID)
    models: tuple[BellowParams, ...] | None = None
    faults: tuple[ScheduledFault, ...] = Field((), max_length=100)


class RunConfig(BaseModel):
    """Everything a run is made from (module docstring)."""

    model_config = _STRICT
    version: Literal[1] = CONFIG_VERSION
    mode: Mode = "custom"
    trajectory: Wave = Field(default_factory=Trajectory)
    admittance: AdmittanceConfig = Field(default_factory=AdmittanceConfig)
    controller: ControllerSettings = Field(default_factory=ControllerSettings)
    rate_hz: float = Field(DEFAULT_RATE_HZ, gt=0, le=MAX_RATE_HZ)
    duration_s: float = Field(60.0, gt=0, le=MAX_DURATION_S)
    realtime: bool = True
    object: ObjectConfig = Field(default_factory=PresetObject)
    limits: LimitsConfig = Field(default_factory=LimitsConfig)
    rig: Literal["sim", "serial"] = "sim"
    simulation: SimulationConfig = Field(default_factory=SimulationConfig)
    protocol: ProtocolConfig | None = None
    suspension: SuspensionConfig = Field(default_factory=SuspensionConfig)

    @model_validator(mode="after")
    def _protocol_mode(self) -> RunConfig:
        if (self.mode == "protocol") != (self.protocol is not None):
            raise ValueError("protocol: a run has a protocol exactly when its mode is 'protocol'")
        return self

    @property
    def object_name(self) -> str:
        """What the run list shows: the preset's name or `calibration:<id>`."""
        return self.object.name

    @property
    def n_steps(self) -> int:
        return round(self.duration_s * self.rate_hz)

    def to_dict(self) -> dict[str, Any]:
        """The stored form (JSON-ready); `RunConfig.from_dict` inverts it exactly."""
        return self.model_dump(mode="json")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunConfig:
        return cls.model_validate(data)
