"""What a RunConfig becomes in the loop: the loop's settings, the object, the simulated rig."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from backend.runconfig.model import LOOP_BELLOW, CalibrationObject, RunConfig
from controller.model.params import BellowParams
from hardware.simulated.faults import FaultyRig
from hardware.simulated.objects import ContactObject, ThreePhaseObject, make_object
from hardware.simulated.rig import SimulatedRig
from loop.closed_loop import LoopSettings


def loop_bellow(config: RunConfig) -> BellowParams:
    """The design bellow of the loop with the run's pressure limits."""
    limits = config.limits
    return replace(
        LOOP_BELLOW,
        pressure_min_pa=limits.pressure_min_pa,
        pressure_max_pa=limits.pressure_max_pa,
    )


def _on_the_loop(models: tuple[BellowParams, ...] | None, bellow: BellowParams):  # type: ignore[no-untyped-def]
    """A profile's models with the loop's limits and travel (their dynamics kept)."""
    if models is None:
        return None
    keep = ("pressure_min_pa", "pressure_max_pa", "travel_min_m", "travel_max_m")
    return tuple(replace(m, **{k: getattr(bellow, k) for k in keep}) for m in models)


def loop_settings(config: RunConfig) -> LoopSettings:
    """The settings the closed loop runs (SI), with the limits on the loop's bellow."""
    bellow = loop_bellow(config)
    c = config.controller
    return LoopSettings(
        rate_hz=config.rate_hz,
        duration_s=config.duration_s,
        trajectory=config.trajectory,
        admittance_enabled=config.admittance.enabled,
        gains=config.admittance.gains,
        gain_ramp_s=config.admittance.ramp_s,
        weights=c.weights.sdre(c.law),
        bellow=bellow,
        velocity_filter_s=c.velocity_filter_s,
        force_limit_n=config.limits.force_limit_n,
        law=c.law,
        assumed_delay_s=c.assumed_delay_s,
        model=_on_the_loop(c.model, bellow),
        protocol=None if config.protocol is None else config.protocol.run_protocol(),
        protocol_seed=config.simulation.seed,
    )


def contact_object(config: RunConfig) -> ContactObject:
    """The object in the lumen: a preset, or the stored calibration's three-phase fit."""
    obj = config.object
    if isinstance(obj, CalibrationObject):
        return ThreePhaseObject(obj.params, np.asarray(obj.contact_m, dtype=float), name=obj.name)
    return make_object(obj.name)


def simulated_rig(config: RunConfig) -> SimulatedRig:
    """The simulated rig of the run: its seed, options, object, limits and profile."""
    sim = config.simulation
    bellow = loop_bellow(config)
    return SimulatedRig(
        contact_object(config),
        seed=sim.seed,
        bellow=bellow,
        options=sim.options,
        models=_on_the_loop(sim.models, bellow),
    )


def run_rig(config: RunConfig) -> SimulatedRig | FaultyRig:
    """The simulated rig a run plays on: with its scheduled faults, if it has any (a run
    without them gets the plain rig, exactly as before)."""
    rig = simulated_rig(config)
    faults = config.simulation.faults
    return FaultyRig(rig, faults) if faults else rig
