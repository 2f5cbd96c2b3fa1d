"""Scheduled faults of the simulated rig, to test what a run does through a transient without
hardware: the link lost (every read raises RigConnectionError), a bellow's force sensor faulty
(it reads NaN), the supply line lost (the regulators cannot pressurise: commands above 0 Pa act
as 0 Pa). Each is active on the rig's own clock over [at_s, at_s + duration_s).

`FaultyRig` wraps a SimulatedRig and leaves it untouched: a run without faults has none of
this in its path, so it computes exactly what it did before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hardware.errors import RigConnectionError
from hardware.rig import N_BELLOWS, FloatArray, Reading, RigInfo
from hardware.simulated.rig import SimulatedRig

FAULT_KINDS = ("link_lost", "sensor_fault", "supply_lost")
#: The latest a fault may start, and the longest it may last (s): a day.
MAX_FAULT_S = 86_400.0


@dataclass(frozen=True)
class ScheduledFault:
    """A fault of `kind` from at_s for duration_s (s, rig time); bellow: the sensor's."""

    kind: Literal["link_lost", "sensor_fault", "supply_lost"]
    at_s: float
    duration_s: float
    bellow: int = 0

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"kind must be one of {FAULT_KINDS}, got {self.kind!r}")
        for name in ("at_s", "duration_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 <= value <= MAX_FAULT_S):
                raise ValueError(f"{name} must be in [0, {MAX_FAULT_S:g}] s, got {value!r}")
        if isinstance(self.bellow, bool) or not 0 <= self.bellow < N_BELLOWS:
            raise ValueError(f"bellow must be 0..{N_BELLOWS - 1}, got {self.bellow!r}")

    def active(self, t_s: float) -> bool:
        return self.at_s <= t_s < self.at_s + self.duration_s


class FaultyRig:
    """A SimulatedRig with its scheduled faults (module docstring)."""

    def __init__(self, rig: SimulatedRig, faults: tuple[ScheduledFault, ...]) -> None:
        self.rig = rig
        self.faults = faults
        self.t_s = 0.0

    def _active(self, kind: str) -> list[ScheduledFault]:
        return [f for f in self.faults if f.kind == kind and f.active(self.t_s)]

    @property
    def info(self) -> RigInfo:
        return self.rig.info

    def read(self) -> Reading:
        if self._active("link_lost"):
            raise RigConnectionError(f"simulated link loss at t = {self.t_s:.3f} s (rig time)")
        reading = self.rig.read()
        faulty = self._active("sensor_fault")
        if not faulty:
            return reading
        force = np.array(reading.force_n, dtype=float)
        for fault in faulty:
            force[fault.bellow] = math.nan
        return Reading(reading.t_s, reading.disp_m, force, reading.pressure_pa)

    def command(self, pressure_pa: FloatArray) -> None:
        if self._active("supply_lost"):
            pressure_pa = np.minimum(pressure_pa, 0.0)
        self.rig.command(pressure_pa)

    def advance(self, dt_s: float) -> None:
        self.rig.advance(dt_s)
        self.t_s += dt_s

    def vent(self) -> None:
        self.rig.vent()

    def declared_delay_s(self, dt_s: float) -> float:
        return self.rig.declared_delay_s(dt_s)

    def close(self) -> None:
        self.rig.close()

    def __getattr__(self, name: str) -> Any:  # the wrapped rig's other attributes (stats, …)
        return getattr(self.rig, name)
