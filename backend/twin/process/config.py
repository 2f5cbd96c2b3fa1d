"""The configuration of a run's twin: the run as it was, on the simulated rig the twin plays.

The twin plays, in this order: the chosen rig profile; else the profile the run's simulated rig
played (simulation.models); else, for a simulated run, its own seed's bellows (they are that
rig's truth); for a serial run, the design bellows of model.md (perturbation 0). Its sensors are
ideal (no noise, no quantisation): the twin is the model's prediction, and what separates it
from the measurement is the model's error plus the sensors' noise. The controller, its model,
the object (preset or stored calibration, copied into the run), the wave and every live change
stay the run's own.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from backend.runconfig.model import RunConfig
from controller.model.params import BellowParams

IDEAL_SENSORS: dict[str, Any] = {
    "disp_noise_m": 0.0,
    "force_noise_n": 0.0,
    "pressure_noise_pa": 0.0,
    "disp_lsb_m": 0.0,
    "force_lsb_n": 0.0,
    "pressure_lsb_pa": 0.0,
}


def plays(source: RunConfig, profile_id: int | None) -> str:
    """What the twin's bellows are, in words."""
    if profile_id is not None:
        return f"rig profile {profile_id}"
    if source.simulation.models is not None:
        return f"rig profile {source.simulation.profile_id} (the run's simulated rig)"
    if source.rig == "sim":
        return f"the simulated rig of seed {source.simulation.seed}"
    return "the design bellows (model.md)"


def twin_config(
    source: RunConfig,
    steps: int,
    profile_id: int | None = None,
    models: tuple[BellowParams, ...] | None = None,
) -> RunConfig:
    """The source run's RunConfig as its twin for `steps` control steps (module docstring)."""
    sim = source.simulation
    options = replace(sim.options, **IDEAL_SENSORS)
    if models is not None:
        sim = sim.model_copy(update={"models": models, "profile_id": profile_id})
    elif sim.models is None and source.rig != "sim":
        options = replace(options, perturbation=0.0)
    sim = sim.model_copy(update={"options": options})
    return source.model_copy(
        update={
            "rig": "sim",
            "realtime": False,
            "duration_s": steps / source.rate_hz,
            "simulation": sim,
        }
    )
