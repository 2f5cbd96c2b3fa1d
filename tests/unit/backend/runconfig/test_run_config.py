"""RunConfig: stored and read back exactly, refusing what the loop would refuse, building the
loop's settings and rig from one value."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from backend.runconfig.build import loop_settings, simulated_rig
from backend.runconfig.model import RunConfig
from controller.contact.model import GELATIN_ROUND
from controller.motion.trajectory import peristaltic_phases

finite = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)  # noqa: E731


@st.composite
def configs(draw: st.DrawFn) -> dict:
    """Valid RunConfig dicts over every section, as a request would give them."""
    identify = draw(st.booleans())
    if identify:
        trajectory = {
            "kind": "multisine",
            "base_hz": draw(finite(0.01, 0.2)),
            "max_hz": draw(finite(0.5, 4.0)),
            "seed": draw(st.integers(0, 1000)),
        }
    else:
        trajectory = {
            "kind": "raised_cosine",
            "amplitude_m": draw(finite(1e-3, 20.8e-3)),
            "frequency_hz": draw(finite(0.01, 0.5)),
            "phase_rad": list(peristaltic_phases()) if draw(st.booleans()) else [0.0] * 5,
        }
    obj = draw(st.sampled_from(["none", "gelatin-round", "balloon", "calibration"]))
    if obj == "calibration":
        params = GELATIN_ROUND.to_dict()
        object_ = {
            "kind": "calibration",
            "calibration_id": draw(st.integers(1, 10**6)),
            "params": params,
            "contact_m": [14.75e-3] * 5,
        }
    else:
        object_ = {"kind": "preset", "name": obj}
    return {
        "mode": "identify" if identify else draw(st.sampled_from(["fasting", "custom"])),
        "trajectory": trajectory,
        "admittance": {
            "enabled": draw(st.booleans()),
            "gains": {
                "mass_kg": draw(finite(1.0, 50.0)),
                "damping_n_s_per_m": draw(finite(0.0, 500.0)),
                "stiffness_n_per_m": draw(finite(10.0, 5000.0)),
                "force_setpoint_n": draw(finite(-1.0, 1.0)),
            },
            "ramp_s": draw(finite(0.0, 5.0)),
        },
        "controller": {
            "law": draw(st.sampled_from(["offset-free", "paper"])),
            "weights": {"q_position_per_m2": draw(finite(1e3, 1e6))},
            "assumed_delay_s": draw(st.none() | finite(0.0, 0.2)),
        },
        "rate_hz": draw(finite(5.0, 500.0)),
        "duration_s": draw(finite(0.5, 3600.0)),
        "realtime": draw(st.booleans()),
        "object": object_,
        "limits": {"force_limit_n": draw(finite(0.1, 10.0))},
        "simulation": {
            "seed": draw(st.integers(0, 2**31 - 1)),
            "options": {
                "delay_steps": draw(st.integers(0, 3)),
                "disp_noise_m": draw(finite(0.0, 1e-4)),
                "valve": {"model": draw(st.sampled_from(["proportional", "solenoid", "pwm"]))},
            },
        },
    }


@settings(max_examples=150, deadline=None)
@given(configs())
def test_stored_and_read_back_exactly(data: dict) -> None:
    resolved = RunConfig.model_validate(data)
    stored = json.loads(json.dumps(resolved.to_dict(), allow_nan=False))
    assert RunConfig.from_dict(stored) == resolved
    assert RunConfig.from_dict(stored).to_dict() == stored


@pytest.mark.parametrize(
    ("patch", "where"),
    [
        ({"rate_hz": math.nan}, "rate_hz"),
        ({"duration_s": 1e9}, "duration_s"),
        ({"admittance": {"gains": {"mass_kg": -1.0}}}, "mass_kg"),
        ({"admittance": {"gains": {"mass_kgg": 1.0}}}, "mass_kgg"),
        ({"trajectory": {"kind": "raised_cosine", "frequency_hz": 3.0}}, "frequency_hz"),
        ({"object": {"kind": "preset", "name": "jelly"}}, "name"),
        ({"simulation": {"options": {"disp_noise_m": math.inf}}}, "disp_noise_m"),
        ({"simulation": {"options": {"delay_steps": 10**9}}}, "delay_steps"),
        ({"controller": {"law": "pid"}}, "law"),
        ({"version": 2}, "version"),
    ],
)
def test_refusals_name_the_field(patch: dict, where: str) -> None:
    with pytest.raises(ValidationError) as err:
        RunConfig.model_validate(patch)
    assert where in str(err.value)


def test_it_builds_the_loop_and_the_rig_it_describes() -> None:
    config = RunConfig.model_validate(
        {
            "rate_hz": 50.0,
            "admittance": {"enabled": False, "gains": {"stiffness_n_per_m": 600.0}},
            "limits": {"force_limit_n": 2.0, "pressure_max_pa": 120e3},
            "simulation": {"seed": 7, "options": {"delay_steps": 2}},
            "object": {"kind": "preset", "name": "balloon"},
        }
    )
    s = loop_settings(config)
    assert s.rate_hz == 50.0 and not s.admittance_enabled
    assert s.gains.stiffness_n_per_m == 600.0 and s.force_limit_n == 2.0
    assert s.bellow.pressure_max_pa == 120e3 and s.bellow.travel_max_m == pytest.approx(31.2e-3)
    assert s.weights.R[0, 0] == pytest.approx(1e-8)  # the offset-free law's default
    rig = simulated_rig(config)
    assert rig.object.name == "balloon" and rig.options.delay_steps == 2
    again = simulated_rig(config)
    np.testing.assert_array_equal(rig.stiffness_n_per_m, again.stiffness_n_per_m)
