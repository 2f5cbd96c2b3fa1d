"""The one interface every rig implements, simulated or real.

A control cycle is: `read()` the sensors, compute, `command()` the pressures, then
`advance(dt_s)` to let one control period of rig time pass. A simulated rig integrates its
physics over `dt_s` without sleeping (pacing to wall-clock time is the runtime's job). A real
rig (SerialRig) paces `advance` with its own deadline clock while it services the line, unless
it was opened with `external_clock=True`: then `advance` only services the line and the caller
paces with hardware.pacing.DeadlinePacer, calling the rig's `service(timeout_s)` while it waits
(see `line_service`). Either way a run has one clock.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

N_BELLOWS = 5


@dataclass(frozen=True, slots=True)
class Reading:
    """One sample of every bellow's sensors, in SI units.

    t_s: rig time of the sample (s); disp_m: radial tip displacement, positive inward (m);
    force_n: contact force, >= 0 (N); pressure_pa: chamber gauge pressure where the rig measures
    it (Pa), else None.
    """

    t_s: float
    disp_m: FloatArray
    force_n: FloatArray
    pressure_pa: FloatArray | None = None


@dataclass(frozen=True, slots=True)
class RigInfo:
    """What a rig says about itself once connected. port: the serial port or URL it is
    connected through; None for a rig that has none (the simulated rig)."""

    kind: str  # "simulated" or "serial"
    n_bellows: int
    firmware_version: str = ""
    port: str | None = None


@runtime_checkable
class Rig(Protocol):
    """A ring of bellows with displacement and force sensors and one pressure channel each."""

    @property
    def info(self) -> RigInfo: ...

    def read(self) -> Reading:
        """Latest sensor reading of every bellow."""
        ...

    def command(self, pressure_pa: FloatArray) -> None:
        """Set the pressure set-point of every bellow (Pa, gauge; negative is vacuum)."""
        ...

    def advance(self, dt_s: float) -> None:
        """Let dt_s seconds of rig time pass (simulate them, or wait for them)."""
        ...

    def vent(self) -> None:
        """Bring every bellow to atmospheric pressure now."""
        ...

    def declared_delay_s(self, dt_s: float) -> float:
        """The sensing-to-actuation delay the controller should compensate at control period
        dt_s (s): how old a reading is when the command computed from it acts."""
        ...

    def close(self) -> None:
        """Vent and release the rig. Safe to call more than once."""
        ...


def line_service(rig: Rig) -> Callable[[float], None] | None:
    """The rig's `service(timeout_s)` when it has a line to service while its caller waits
    (a SerialRig with an external clock), else None (a simulated rig: nothing to service)."""
    service = getattr(rig, "service", None)
    return service if callable(service) and getattr(rig, "external_clock", False) else None
