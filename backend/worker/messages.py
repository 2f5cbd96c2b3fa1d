"""What crosses the pipes between the server and the worker: frozen dataclasses, both ways,
dispatched with `match` on each side.

Commands in, on the command pipe: StartRun, StopRun, AbortRun, SetMode, ContinueHold,
PauseRun, Shutdown. Gains do not
use the pipe: they go through a one-slot mailbox (GainsMailbox, latest wins), and the emergency
stop has a channel of its own (EstopChannel); see backend.worker.channels.

Messages out, on the output pipe: Samples, WorkerEvent, Started, Ended, Status. A Samples batch
row is t_s, then each SAMPLE_FIELDS name for bellows 0..4 (field-major): one array per batch, so
a pickle carries k steps instead of k pickles of 35 floats.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.runconfig.model import RunConfig
from backend.runconfig.timeline import TimelineChange, TimelineEnd
from controller.laws.admittance import AdmittanceGains
from loop.closed_loop import SAMPLE_FIELDS, Sample

N_BELLOWS = 5
BATCH_COLUMNS = 1 + len(SAMPLE_FIELDS) * N_BELLOWS


@dataclass(frozen=True)
class RunSpec:
    """A run as the worker needs it: its RunConfig, how to batch its samples, the live changes
    to replay at their steps (none for a run of its own), and how it ends after its last step
    (None: `completed`; a replay of a stopped or e-stopped run: as its source did)."""

    run_id: int
    config: RunConfig
    batch_steps: int = 64
    flush_s: float = 0.05
    timeline: tuple[TimelineChange, ...] = ()
    ending: TimelineEnd | None = None
    #: Watch for suspensions (backend.worker.suspension); a replay applies its source's instead.
    supervised: bool = True
    #: A replay ends at its source's last step, whatever it holds (ClosedLoop.stop_at_step).
    stop_at_step: int | None = None

    @property
    def realtime(self) -> bool:
        return self.config.realtime


@dataclass(frozen=True)
class WorkerConfig:
    """What the worker needs from the service settings."""

    rig: str = "sim"
    serial_port: str | None = None
    pressure_min_pa: float = -80e3
    pressure_max_pa: float = 150e3
    force_limit_n: float = 5.0
    status_period_s: float = 0.5
    nice: int = -10  # scheduling priority asked for (applied only where permitted)
    rt_priority: int = 10  # SCHED_FIFO priority of real-time runs; 0 keeps normal scheduling


# -- commands (server -> worker) ---------------------------------------------------------------


@dataclass(frozen=True)
class StartRun:
    """Start a run, unless an e-stop newer than estop_seq (the last one the server had sent
    when it decided to start) arrived meanwhile: then the run is refused, `aborted`."""

    spec: RunSpec
    estop_seq: int = 0


@dataclass(frozen=True)
class StopRun:
    """End the live run `stopped` (the operator asked). requested_s: time.monotonic() when the
    request arrived (CLOCK_MONOTONIC is one clock for every process), so the worker can say how
    long the stop took to act."""

    run_id: int
    reason: str = "stopped by the operator"
    requested_s: float | None = None
    operator: str = ""  # who asked ("" when the request named no one), kept in the stop event


@dataclass(frozen=True)
class AbortRun:
    """Vent and end the live run `aborted` with this reason (e.g. its data cannot be kept)."""

    run_id: int
    reason: str
    event_kind: str = "fault"


@dataclass(frozen=True)
class SetGains:
    """New admittance gains (SI) ramped over ramp_s (None: the run's default); enabled None
    keeps the admittance on or off as it is. Carried by the GainsMailbox, not the pipe."""

    run_id: int
    mass_kg: float
    damping_n_s_per_m: float
    stiffness_n_per_m: float
    force_setpoint_n: float
    ramp_s: float | None = None
    enabled: bool | None = None

    def gains(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in SET_GAINS_FIELDS}


#: The gains a live change carries: SetGains' fields that are AdmittanceGains' too.
SET_GAINS_FIELDS = tuple(
    f.name for f in fields(SetGains) if f.name in AdmittanceGains.__dataclass_fields__
)


@dataclass(frozen=True)
class SetMode:
    run_id: int
    mode: str
    trajectory: dict[str, Any]
    admittance_enabled: bool


@dataclass(frozen=True)
class ContinueHold:
    """An operator continues the hold a protocol run waits in (who: "" when unnamed)."""

    run_id: int
    operator: str = ""


@dataclass(frozen=True)
class PauseRun:
    """An operator pauses the live run (a suspension, relaxed under control) or, with
    resume, lets a paused one go on."""

    run_id: int
    operator: str = ""
    resume: bool = False


@dataclass(frozen=True)
class Shutdown:
    """Vent, end a live run `interrupted`, and exit."""


Command = StartRun | StopRun | AbortRun | SetMode | ContinueHold | PauseRun | Shutdown


# -- messages (worker -> server) ---------------------------------------------------------------


@dataclass(frozen=True)
class Samples:
    run_id: int
    start_step: int
    batch: NDArray[np.float64]  # (k, BATCH_COLUMNS)
    sent_wall_s: float


@dataclass(frozen=True, kw_only=True)
class WorkerEvent:
    """Something that happened in the worker (a run's start, a live change, a stall, a fault),
    which the server stores as an Event row and streams. Fields in the Event table's order,
    keyword-only so that no call can swap the run time and the run id."""

    t_s: float | None
    kind: str
    message: str
    run_id: int | None
    data: dict[str, Any] | None = None


@dataclass(frozen=True)
class Started:
    run_id: int
    rig: dict[str, Any]


@dataclass(frozen=True)
class Ended:
    run_id: int
    status: str
    reason: str
    steps: int


@dataclass(frozen=True)
class Status:
    status: dict[str, Any]


Message = Samples | WorkerEvent | Started | Ended | Status


def pack_row(out: NDArray[np.float64], sample: Sample) -> None:
    """Write one sample into a batch row `out` of length BATCH_COLUMNS."""
    out[0] = sample.t_s
    for i, name in enumerate(SAMPLE_FIELDS):
        out[1 + i * N_BELLOWS : 1 + (i + 1) * N_BELLOWS] = getattr(sample, name)


def unpack_field(batch: NDArray[np.float64], name: str) -> NDArray[np.float64]:
    """The (k, 5) column block of field `name` in a packed batch."""
    i = SAMPLE_FIELDS.index(name)
    return batch[:, 1 + i * N_BELLOWS : 1 + (i + 1) * N_BELLOWS]
