"""backend.api.encoded_json against the standard library's json: the same values after parsing,
every float exactly, a non-finite one as null, strided arrays and nested mappings included."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from backend.api.encoded_json import encode, encoded_json

floats = hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=2, max_side=6))
ints = hnp.arrays(np.int64, st.integers(0, 8))


def reference(value: Any) -> Any:
    """What the API documents, built without orjson: lists, a non-finite float as None."""
    if isinstance(value, dict):
        return {str(k): reference(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return reference(value.tolist())
    if isinstance(value, list):
        return [reference(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@settings(max_examples=200, deadline=None)
@given(
    a=floats,
    b=ints,
    scalar=st.one_of(st.none(), st.integers(-(2**53), 2**53), st.text(max_size=5)),
    stride=st.integers(1, 3),
)
def test_encode_parses_back_to_the_reference(a: Any, b: Any, scalar: Any, stride: int) -> None:
    body = {
        "a": a,
        "strided": a[::stride],
        "transposed": a.T,
        "nested": {"b": b[::stride], "deeper": {"s": scalar}},
        "plain": [1.5, float("nan")],
    }
    assert json.loads(encode(body)) == reference(body)


def test_floats_round_trip_exactly_and_the_response_is_json() -> None:
    values = np.array([0.1 + 0.2, 1e-5, -0.0, 5e-324, 1.7976931348623157e308, np.inf, -np.inf])
    parsed = json.loads(encoded_json({"v": values}).body)["v"]
    assert parsed[:5] == values[:5].tolist() and math.copysign(1.0, parsed[2]) == -1.0
    assert parsed[5:] == [None, None]
    assert encoded_json({}).media_type == "application/json"


def test_an_object_that_is_not_json_is_refused_by_name() -> None:
    with pytest.raises(TypeError, match="not JSON serializable: object"):
        encode({"x": object()})
