"""Large JSON answers encoded in the request's thread, in pieces, so the event loop that answers
the e-stop never waits behind one.

FastAPI encodes what a handler returns (jsonable_encoder and json.dumps, or pydantic's
dump_json for a response model) on the event loop, whatever thread ran the handler. A run's
samples or a twin overlay (10^5 numbers) held the loop and the GIL 50 ms and more per answer,
a list of 1000 runs 8 ms, and sixteen concurrent reads pushed the e-stop's answer past 100 ms.
A handler that returns `encoded_json(body)` hands FastAPI a finished Response, built in its
own thread: one orjson (or pydantic) call per array, model or ROWS_PER_CALL rows of a table,
each a few milliseconds at most, so the GIL changes hands between them (every switch interval,
1 ms in `antrum serve`).

orjson writes numpy arrays directly and a non-finite float as null, as the API documents for a
raw sample the sensors did not give, and a UTC datetime with "Z", as pydantic does.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import orjson
from fastapi.responses import Response
from pydantic import BaseModel

_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_UTC_Z
#: Rows of a list of mappings (a study's points: up to 100,000 of about 32 values) per call.
ROWS_PER_CALL = 2000


def _contiguous(value: Any) -> Any:
    """orjson's fallback: it writes C-contiguous arrays only, so a strided view is copied."""
    if isinstance(value, np.ndarray) and not value.flags.c_contiguous:
        return np.ascontiguousarray(value)
    raise TypeError(f"{type(value).__name__} is not JSON")


def encode(value: Any) -> bytes:
    """value as JSON text: a mapping key by key, a list of models item by item and a list of
    mappings ROWS_PER_CALL rows at a time (each part encoded separately); a model by pydantic,
    as FastAPI would (by alias); anything else (an array, a list of numbers, a scalar) in one
    orjson call."""
    if isinstance(value, Mapping):
        parts = [orjson.dumps(str(key)) + b":" + encode(item) for key, item in value.items()]
        return b"{" + b",".join(parts) + b"}"
    if isinstance(value, BaseModel):
        return value.model_dump_json(by_alias=True).encode()
    if isinstance(value, list | tuple) and value:
        if any(isinstance(item, BaseModel) for item in value):
            return b"[" + b",".join(encode(item) for item in value) + b"]"
        if isinstance(value[0], Mapping) and len(value) > ROWS_PER_CALL:
            rows = [_dumps(list(value[i : i + ROWS_PER_CALL]))[1:-1]
                    for i in range(0, len(value), ROWS_PER_CALL)]  # fmt: skip
            return b"[" + b",".join(rows) + b"]"
    return _dumps(value)


def _dumps(value: Any) -> bytes:
    return orjson.dumps(value, option=_OPTIONS, default=_contiguous)


def encoded_json(body: Mapping[str, Any] | list[Any]) -> Response:
    """A finished application/json Response of `body` (see the module's docstring)."""
    return Response(encode(body), media_type="application/json")
