"""Rules the OpenAPI document states in its own terms, checked against the server's: the
operator's pattern against str.strip, integer bounds against their ints, request types."""

from __future__ import annotations

import re
import sys

import pytest
from pydantic import ValidationError

from backend.api.openapi import exact_integers
from backend.api.schemas import NAMED, AlarmAckIn, StopRequest
from backend.runconfig.model import MAX_ID
from backend.runconfig.request import NO_NUL, RunCreate, WeightsIn


def test_the_operators_pattern_is_strs_idea_of_white_space() -> None:
    """A character alone is a name exactly when str.strip would keep it and it is not NUL."""
    for code in range(sys.maxunicode + 1):
        char = chr(code)
        named = re.fullmatch(NAMED, char) is not None
        assert named == (not char.isspace() and char != "\x00"), hex(code)
    assert re.fullmatch(NAMED, " \u3000sj\t ") and not re.fullmatch(NAMED, "sj\x00")


def test_text_states_that_it_has_no_nul() -> None:
    schema = StopRequest.model_json_schema()["properties"]["operator"]
    assert schema["pattern"] == NO_NUL and re.search(NO_NUL, "\x00a") is None
    with pytest.raises(ValidationError, match="NUL"):
        StopRequest(operator="a\x00")


def test_an_operator_is_kept_without_its_surrounding_white_space() -> None:
    assert AlarmAckIn(keys=["run:1"], operator="\u3000 sj\t").operator == "sj"
    with pytest.raises(ValidationError, match="say who acknowledges"):
        AlarmAckIn(keys=["run:1"], operator="\x1c\x85")


def test_integer_bounds_are_written_as_integers() -> None:
    """FastAPI's OpenAPI model turns 2^63 - 1 into the float 2^63; it goes back exactly."""
    schema = {
        "a": {"type": "integer", "minimum": 1.0, "maximum": float(MAX_ID)},
        "b": [{"anyOf": [{"type": "integer", "exclusiveMaximum": 100000.0}]}],
        "c": {"type": "number", "maximum": 1.0},
    }
    exact_integers(schema)
    assert schema["a"] == {"type": "integer", "minimum": 1, "maximum": MAX_ID}
    assert schema["b"][0]["anyOf"][0]["exclusiveMaximum"] == 100000
    assert isinstance(schema["a"]["maximum"], int) and isinstance(schema["c"]["maximum"], float)


def test_a_partial_of_a_model_keeps_its_fields_bounds() -> None:
    q = WeightsIn.model_json_schema()["properties"]["q_position_per_m2"]["anyOf"][0]
    assert q == {"type": "number", "exclusiveMinimum": 0, "maximum": 1e12}
    with pytest.raises(ValidationError, match="q_position_per_m2"):
        WeightsIn(q_position_per_m2=-1.0)


def test_a_request_takes_an_array_for_a_tuple_and_integral_numbers_for_integers() -> None:
    request = RunCreate.model_validate(
        {"seed": 3.0, "trajectory": {"amplitude_scale": [1, 1, 0.5, 1, 1]}}
    )
    assert request.seed == 3 and isinstance(request.seed, int)
    assert request.trajectory is not None
    assert request.trajectory.amplitude_scale == (1.0, 1.0, 0.5, 1.0, 1.0)
    for bad in ({"seed": "3"}, {"seed": False}, {"realtime": 1}, {"duration_s": "2"}):
        with pytest.raises(ValidationError, match=next(iter(bad))):
            RunCreate.model_validate(bad)
