"""Build the worker's rig: a simulated rig per run (its object from the run), or the serial rig."""

from __future__ import annotations

from backend.runconfig.build import run_rig
from backend.runconfig.model import RunConfig
from hardware.rig import Rig


def make_sim_rig(config: RunConfig) -> Rig:
    """The run's simulated rig: its seed, options, object, limits, profile and scheduled
    faults (RunConfig)."""
    return run_rig(config)


def make_serial_rig(
    port: str, *, force_limit_n: float, pressure_min_pa: float, pressure_max_pa: float
) -> Rig:
    """The real rig, paced by the worker's clock (external_clock: its `advance` does not wait);
    imported lazily so the simulated service never needs pyserial."""
    from hardware.serial.rig import SerialRig

    return SerialRig(
        port,
        force_limit_n=force_limit_n,
        pressure_min_pa=pressure_min_pa,
        pressure_max_pa=pressure_max_pa,
        external_clock=True,
    )
