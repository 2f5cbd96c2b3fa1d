"""Build the worker's rig: a simulated rig per run (its object from the run), or the serial rig."""

from __future__ import annotations

from typing import Any

import numpy as np

from controller.contact import ThreePhaseParams
from hardware.rig import Rig
from hardware.simulated.objects import ContactObject, ThreePhaseObject, make_object
from hardware.simulated.rig import SimulatedRig


def make_contact_object(spec: dict[str, Any]) -> ContactObject:
    """The object of a run: a preset by name, or a stored three-phase fit at its contact points."""
    if spec["kind"] == "preset":
        return make_object(spec["name"])
    if spec["kind"] == "three_phase":
        params = ThreePhaseParams.from_dict(spec["params"])
        contact_m = np.asarray(spec["contact_m"], dtype=float)
        return ThreePhaseObject(params, contact_m, name=spec.get("name", "calibration"))
    raise ValueError(f"object_spec.kind must be 'preset' or 'three_phase', got {spec['kind']!r}")


def make_sim_rig(spec: dict[str, Any], seed: int) -> Rig:
    return SimulatedRig(make_contact_object(spec), seed=seed)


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
