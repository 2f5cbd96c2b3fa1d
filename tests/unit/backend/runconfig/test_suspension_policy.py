"""A run's suspension policy, layered by the one resolver: SuspensionConfig's defaults, the
lab's settings, the protocol's own policy, the run's own fields; a protocol's policy is
checked field by field as a run's is."""

from __future__ import annotations

from typing import Any

import pytest
from pydantic import ValidationError

from backend.runconfig.protocol import ProtocolSteps
from backend.runconfig.request import RunCreate
from backend.runconfig.resolve import NoLookups, ServiceDefaults, resolve

STEPS: list[dict[str, Any]] = [
    {"kind": "wave", "name": "w", "duration_s": 20.0, "amplitude_m": 0.01, "frequency_hz": 0.1}
]


def protocol(**suspension: Any) -> dict[str, Any]:
    return {"name": "sampling", "steps": STEPS, "suspension": suspension or None}


def test_each_layer_goes_over_the_one_before() -> None:
    lab = ServiceDefaults(suspension={"max_hold_s": 900.0, "resume_after_s": 5.0})
    theirs = protocol(max_hold_s=1800.0, soft_force_s=4.0)
    plain = resolve(RunCreate(protocol=protocol()), lab, NoLookups()).suspension
    assert (plain.max_hold_s, plain.resume_after_s, plain.soft_force_s) == (900.0, 5.0, 2.0)
    own = resolve(RunCreate(protocol=theirs), lab, NoLookups()).suspension
    assert (own.max_hold_s, own.resume_after_s, own.soft_force_s) == (1800.0, 5.0, 4.0)
    request = RunCreate(protocol=theirs, suspension={"soft_force_s": 1.0})
    run = resolve(request, lab, NoLookups()).suspension
    assert (run.max_hold_s, run.resume_after_s, run.soft_force_s) == (1800.0, 5.0, 1.0)
    # the run's config copies the protocol with its policy: a replay holds as the run did
    config = resolve(request, lab, NoLookups())
    assert config.protocol is not None and config.protocol.suspension == {
        "max_hold_s": 1800.0,
        "soft_force_s": 4.0,
    }


@pytest.mark.parametrize(
    ("policy", "words"),
    [
        ({"max_hold": 900}, "max_hold: Extra inputs are not permitted"),
        ({"max_hold_s": -1}, "max_hold_s: Input should be greater than 0"),
        ({"enabled": "maybe"}, "enabled: Input should be a valid boolean"),
    ],
)
def test_a_protocols_policy_is_checked_field_by_field(policy: dict[str, Any], words: str) -> None:
    with pytest.raises(ValidationError) as refused:
        ProtocolSteps.model_validate(protocol(**policy))
    (error,) = refused.value.errors()
    assert error["loc"] == ("suspension",) and words in error["msg"], error
