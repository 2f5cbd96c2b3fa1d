"""The OpenAPI document says what the routes really answer: every status code a route can give
(the guard's 400/401/403/415, 404 for an unknown id, 409 for a state that refuses it, 413, 503),
and 422 bodies in their one shape: `detail` a list of field errors {loc, msg, type}
(backend.api.errors); the bearer token every route but /api/health needs when the service has
one (backend.api.guard); and integer bounds as the integers they are (FastAPI's OpenAPI models
hold `maximum` as a float, which turned SQLite's largest id 2^63 - 1 into 2^63)."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from backend.api.guard import OPEN_PATHS
from backend.api.schemas import CalibrationFromRun
from backend.runconfig.model import MAX_ID

ERROR_SCHEMA = {
    "title": "Error",
    "type": "object",
    "properties": {"detail": {"type": "string"}},
    "required": ["detail"],
}
#: Every 422's body (backend.api.errors.refusal_items), for pydantic's refusals and the domain's.
VALIDATION_ERROR = {
    "title": "ValidationError",
    "type": "object",
    "properties": {
        "loc": {
            "title": "Location",
            "description": "where: body, query or path, then the field's path",
            "type": "array",
            "items": {"anyOf": [{"type": "string"}, {"type": "integer"}]},
        },
        "msg": {
            "title": "Message",
            "description": "what is wrong, in plain words",
            "type": "string",
        },
        "type": {"title": "Error Type", "type": "string"},
    },
    "required": ["loc", "msg", "type"],
}
HTTP_VALIDATION_ERROR = {
    "title": "HTTPValidationError",
    "type": "object",
    "properties": {
        "detail": {
            "title": "Detail",
            "type": "array",
            "items": {"$ref": "#/components/schemas/ValidationError"},
        }
    },
    "required": ["detail"],
}
DESCRIPTIONS = {
    "400": "Host header not served here, or a body that cannot be read",
    "401": "the API token is missing or wrong (with ANTRUM_API_TOKEN set)",
    "403": "cross-origin request refused",
    "404": "not found",
    "405": "method not allowed",
    "409": "the current state refuses it: the live run, a running study, a run still live, a "
    "study without the candidate or recommendation asked for, a run not waiting in a hold, a "
    "queue changed since its token was read, a queue item no longer queued",
    "413": "request body above ANTRUM_JSON_BODY_MAX_BYTES (the calibration upload: "
    "ANTRUM_UPLOAD_MAX_BYTES), refused before it is read",
    "415": "content type not accepted",
    "422": "invalid input: detail is a list of {loc, msg, type}, loc naming the field and msg "
    "saying in plain words what is wrong with it",
    "503": "the worker or the database cannot take this now; retry",
}
MUTATING = {"post", "put", "patch", "delete"}
#: Extra codes of particular operations (method, path).
EXTRA = {
    ("post", "/api/runs"): ("409",),
    ("post", "/api/runs/{run_id}/stop"): ("409",),
    ("post", "/api/runs/{run_id}/replay"): ("409",),
    ("put", "/api/runs/{run_id}/admittance"): ("409",),
    ("put", "/api/runs/{run_id}/mode"): ("409",),
    ("delete", "/api/runs/{run_id}"): ("409",),
    ("get", "/api/runs/{run_id}/metrics"): ("409",),
    ("get", "/api/compare"): ("404", "409"),
    ("post", "/api/alarms/ack"): ("404",),
    ("post", "/api/calibrations"): ("404", "409", "422"),
    ("post", "/api/profiles"): ("404", "409"),
    ("get", "/api/profiles/compare"): ("404",),
    ("get", "/api/runs/{run_id}/twin"): ("409",),
    ("get", "/api/runs/{run_id}/difference"): ("409",),
    ("post", "/api/studies"): ("409",),
    ("post", "/api/studies/{study_id}/stop"): ("409",),
    ("delete", "/api/studies/{study_id}"): ("409",),
    ("post", "/api/studies/{study_id}/points/{point_index}/run"): ("409",),
    ("post", "/api/studies/{study_id}/apply"): ("409",),
    ("post", "/api/runs/{run_id}/continue"): ("409",),
    ("post", "/api/runs/{run_id}/pause"): ("409",),
    ("post", "/api/runs/{run_id}/resume"): ("409",),
    ("get", "/api/protocols/preview"): ("404",),
    ("post", "/api/queue/items"): ("404", "409"),
    ("patch", "/api/queue/items/{uid}"): ("409",),
    ("post", "/api/queue/items/{uid}/move"): ("409",),
    ("delete", "/api/queue/items/{uid}"): ("409",),
    ("post", "/api/queue/history/{uid}/requeue"): ("409",),
}
BEARER = {"type": "http", "scheme": "bearer", "description": "the ANTRUM_API_TOKEN"}
_BOUNDS = ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum")


def _codes(method: str, path: str) -> list[str]:
    codes = ["400", "401", "503"]
    if method in MUTATING:
        codes += ["403", "413", "415"]
    if "{" in path:
        codes.append("404")
    return codes + list(EXTRA.get((method, path), ()))


def exact_integers(node: Any) -> None:
    """Every bound of an integer schema in `node` back to an int, in place: MAX_ID where the
    float is 2^63 (float(MAX_ID)), the integral float itself elsewhere (every other bound is
    below 2^53, where floats hold integers exactly)."""
    if isinstance(node, list):
        for item in node:
            exact_integers(item)
    if not isinstance(node, dict):
        return
    if node.get("type") == "integer":
        for key in _BOUNDS:
            bound = node.get(key)
            if isinstance(bound, float) and bound.is_integer():
                node[key] = MAX_ID if bound == float(MAX_ID) else int(bound)
    for value in node.values():
        exact_integers(value)


def secure(schema: dict[str, Any], open_reads: bool) -> None:
    """Declare the bearer token on every operation but OPEN_PATHS' (`open_reads`: GETs may
    also go without it, as they may from loopback clients with open_reads_on_loopback)."""
    schema["components"]["securitySchemes"] = {"bearer": BEARER}
    for path, item in schema.get("paths", {}).items():
        if path in OPEN_PATHS:
            continue
        for method, operation in item.items():
            optional = open_reads and method in ("get", "head")
            operation["security"] = [{"bearer": []}, {}] if optional else [{"bearer": []}]


def document(app: FastAPI) -> dict[str, Any]:
    schema = get_openapi(title=app.title, version=app.version, routes=app.routes)
    exact_integers(schema)
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    components["Error"] = ERROR_SCHEMA
    # Bodies a route reads itself (the calibration upload takes JSON or a form).
    components.setdefault("CalibrationFromRun", CalibrationFromRun.model_json_schema())
    components["ValidationError"] = VALIDATION_ERROR
    components["HTTPValidationError"] = HTTP_VALIDATION_ERROR
    error = {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}
    invalid = {"application/json": {"schema": {"$ref": "#/components/schemas/HTTPValidationError"}}}
    for path, item in schema.get("paths", {}).items():
        for method, operation in item.items():
            responses = operation.setdefault("responses", {})
            for code in _codes(method, path):
                content = invalid if code == "422" else error
                responses.setdefault(code, {"description": DESCRIPTIONS[code], "content": content})
    settings = app.state.settings
    if settings.api_token is not None:
        secure(schema, settings.open_reads_on_loopback)
    return schema


def install(app: FastAPI) -> None:
    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = document(app)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
