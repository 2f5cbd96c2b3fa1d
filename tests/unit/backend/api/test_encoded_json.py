"""backend.api.encoded_json against the standard library's json: the same values after parsing,
every float exactly, a non-finite one as null, strided arrays and nested mappings included."""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from pydantic import TypeAdapter

import backend.api.encoded_json as encoded_json_module
from backend.api.encoded_json import encode, encoded_json
from backend.api.public import RunPublic, RunsPublic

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


def test_models_as_fastapi_would_write_them() -> None:
    """The runs list's models: the same JSON as FastAPI's response-model path (pydantic's
    dump_json), a NaN in a configuration and a UTC time included."""
    when = datetime(2026, 12, 16, 14, 0, 0, 123456, tzinfo=UTC)
    run = RunPublic(name="r", operator="", notes="", object="gel", mode="fasting", id=1,
                    status="ended", reason="", config={"k": math.nan, "when": "x"},
                    metrics=None, created_at=when, started_at=None, ended_at=when,
                    n_samples=5, software_version="0", data_incomplete=False,
                    source_run_id=None)  # fmt: skip
    body = {"data": [run, run], "count": 2}
    expected = TypeAdapter(RunsPublic).dump_json(RunsPublic(data=[run, run], count=2))
    assert json.loads(encode(body)) == json.loads(expected)


def test_a_long_table_in_pieces_and_times_with_z(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(encoded_json_module, "ROWS_PER_CALL", 3)
    when = datetime(2026, 12, 16, 14, 0, tzinfo=UTC)
    rows = [{"i": i, "x": i / 3, "bad": math.inf, "at": when} for i in range(10)]
    parsed = json.loads(encode(rows))
    assert parsed == [{"i": i, "x": i / 3, "bad": None, "at": "2026-12-16T14:00:00Z"}
                      for i in range(10)]  # fmt: skip
    assert json.loads(encode([])) == [] and json.loads(encode(rows[:2])) == parsed[:2]
