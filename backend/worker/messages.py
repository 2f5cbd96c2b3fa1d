"""What crosses the pipes between the server and the worker (all plain picklable values).

Commands in (dicts with a "cmd" key): start {spec: RunSpec}, stop, estop, set_gains {gains,
ramp_s, enabled}, set_mode {mode, trajectory, admittance_enabled}, shutdown.

Messages out (tuples, kind first):
    ("samples", run_id, start_step, batch (k, 36) float64, sent_wall_s)
    ("event", run_id | None, t_s | None, kind, message, data | None)
    ("started", run_id, rig_info dict)
    ("ended", run_id, status, reason, steps)
    ("status", dict)
A batch row is t_s, then each SAMPLE_FIELDS name for bellows 0..4 (field-major): one array per
batch, so a pickle carries k steps instead of k pickles of 35 floats.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hardware.closed_loop import SAMPLE_FIELDS, LoopSettings, Sample

N_BELLOWS = 5
BATCH_COLUMNS = 1 + len(SAMPLE_FIELDS) * N_BELLOWS


@dataclass(frozen=True)
class RunSpec:
    """A run as the worker needs it: the loop settings and how to build the rig's object.

    object_spec: {"kind": "preset", "name": <OBJECT_NAMES entry>} or {"kind": "three_phase",
    "params": ThreePhaseParams.to_dict(), "contact_m": [5 floats]}.
    """

    run_id: int
    settings: LoopSettings
    object_spec: dict[str, Any]
    seed: int = 1
    realtime: bool = True
    batch_steps: int = 64
    flush_s: float = 0.05
    extra: dict[str, Any] = field(default_factory=dict)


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


def pack_row(out: NDArray[np.float64], sample: Sample) -> None:
    """Write one sample into a batch row `out` of length BATCH_COLUMNS."""
    out[0] = sample.t_s
    for i, name in enumerate(SAMPLE_FIELDS):
        out[1 + i * N_BELLOWS : 1 + (i + 1) * N_BELLOWS] = getattr(sample, name)


def unpack_field(batch: NDArray[np.float64], name: str) -> NDArray[np.float64]:
    """The (k, 5) column block of field `name` in a packed batch."""
    i = SAMPLE_FIELDS.index(name)
    return batch[:, 1 + i * N_BELLOWS : 1 + (i + 1) * N_BELLOWS]
