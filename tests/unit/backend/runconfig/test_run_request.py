"""The run request: the run page's words for admittance on and off mean its `enabled`, and
anything else that is not an object is refused saying what is accepted."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from backend.runconfig.request import RunCreate, given


@pytest.mark.parametrize(("word", "enabled"), [("on", True), ("off", False)])
def test_on_and_off_are_enabled(word: str, enabled: bool) -> None:
    as_word = RunCreate.model_validate({"admittance": word})
    as_object = RunCreate.model_validate({"admittance": {"enabled": enabled}})
    assert as_word == as_object
    assert given(as_word.admittance) == {"enabled": enabled}


def test_an_object_and_none_are_as_before() -> None:
    assert RunCreate.model_validate({}).admittance is None
    gains = RunCreate.model_validate({"admittance": {"mass_kg": 3.0}}).admittance
    assert given(gains) == {"mass_kg": 3.0}


@pytest.mark.parametrize("wrong", ["of", "OFF", True, 0, [False]])
def test_anything_else_names_the_shape_accepted(wrong: object) -> None:
    with pytest.raises(ValidationError) as refused:
        RunCreate.model_validate({"admittance": wrong})
    (item,) = refused.value.errors()
    assert item["loc"] == ("admittance",)
    assert 'expected "on", "off" or an object like {"enabled": false' in item["msg"]
    assert "mass_kg" in item["msg"] and "enabled" in item["msg"]


def test_the_openapi_shows_both_shapes() -> None:
    shapes = RunCreate.model_json_schema()["properties"]["admittance"]["anyOf"]
    assert {"enum": ["on", "off"], "type": "string"} in shapes
    assert {"$ref": "#/$defs/AdmittanceIn"} in shapes and {"type": "null"} in shapes
