"""What the page (and a script) needs to build a run request: every default and limit, read from
their one source, never restated.

    n_bellows   hardware.rig.N_BELLOWS
    modes       each mode's RunConfig as this service resolves a bare request for it (the
                mode's wave, admittance on or off, the service's rate, limits and seed)
    limits      bounds of the request fields the page offers (RunConfig's and the simulated
                rig's own validation constants), the laws and valve models, the sample budget
    service     the defaults the service's settings put under every run
    study_base  the default and bounds of a gain study's duration_s and rate_hz per point
                (backend.studies.spec.base_defaults: StudyBase's own schema)

and the objects a run may name: the presets, then the stored calibrations.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from sqlmodel import Session

from backend.db import crud
from backend.runconfig.model import MAX_DURATION_S, MAX_RATE_HZ, MIN_RATE_HZ, Mode
from backend.runconfig.request import CALIBRATION_PREFIX, RunCreate
from backend.runconfig.resolve import NoLookups, resolve
from backend.runs.admission import Limits
from backend.studies.spec import base_defaults
from controller.laws.design import LAWS
from hardware.rig import N_BELLOWS
from hardware.simulated.actuator import VALVE_MODELS
from hardware.simulated.objects import OBJECT_DESCRIPTIONS, ThreePhaseObject, make_object
from hardware.simulated.rig import MAX_DELAY_STEPS, OPTION_BOUNDS, SCALE_BOUNDS, SCALE_OPTIONS

#: The modes the run form offers (a protocol run is chosen by its protocol, not a mode).
MODES: tuple[str, ...] = tuple(m for m in Mode.__args__ if m != "protocol")


def simulation_bounds() -> dict[str, dict[str, float]]:
    """{option: {minimum, maximum}} of the simulated rig's numeric options (SI)."""
    bounds = {name: {"minimum": 0.0, "maximum": upper} for name, upper in OPTION_BOUNDS.items()}
    low, high = SCALE_BOUNDS
    bounds.update({name: {"minimum": low, "maximum": high} for name in SCALE_OPTIONS})
    bounds["delay_steps"] = {"minimum": 0, "maximum": MAX_DELAY_STEPS}
    bounds["perturbation"] = {"minimum": 0.0, "exclusiveMaximum": 0.5}
    return bounds


def defaults_document(limits: Limits) -> dict[str, Any]:
    modes = {
        mode: resolve(RunCreate(mode=mode), limits.defaults, NoLookups()).to_dict()
        for mode in MODES
    }
    return {
        "n_bellows": N_BELLOWS,
        "modes": modes,
        "limits": {
            "duration_s": {"exclusiveMinimum": 0, "maximum": MAX_DURATION_S},
            "rate_hz": {"minimum": MIN_RATE_HZ, "maximum": MAX_RATE_HZ},
            "seed": {"minimum": 0, "maximum": 2**31 - 1},
            "simulation_options": simulation_bounds(),
            "valve_models": list(VALVE_MODELS),
            "laws": list(LAWS),
            "sample_budget_steps": limits.sample_budget_steps,
        },
        "service": asdict(limits.defaults),
        "study_base": base_defaults(),
    }


def preset_entry(name: str) -> dict[str, Any]:
    """A preset object: its name, what it is, where each bellow touches it (m; None for the
    balloon and the empty lumen, whose contact is not a fixed depth)."""
    obj = make_object(name)
    contact = obj.contact_m.tolist() if isinstance(obj, ThreePhaseObject) else None
    return {
        "name": name,
        "kind": "preset",
        "description": OBJECT_DESCRIPTIONS[name],
        "contact_m": contact,
        "usable": True,
    }


def objects_list(session: Session) -> list[dict[str, Any]]:
    """The presets, then every stored calibration (usable once it has a fit)."""
    data = [preset_entry(name) for name in OBJECT_DESCRIPTIONS]
    for cal in crud.list_calibrations(session):
        data.append(
            {
                "name": f"{CALIBRATION_PREFIX}{cal.id}",
                "kind": "calibration",
                "calibration_id": cal.id,
                "description": f"calibration #{cal.id}: {cal.name}",
                "contact_m": cal.contact_m,
                "r2": (cal.r2 or {}).get("three_phase"),
                "usable": cal.params is not None and cal.contact_m is not None,
            }
        )
    return data
