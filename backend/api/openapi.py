"""The OpenAPI document says what the routes really answer: every status code a route can give
(the guard's 400/401/403/415, 404 for an unknown id, 409 for a live-run conflict, 413, 503),
and 422 bodies in their one shape: `detail` a list of field errors {loc, msg, type}
(backend.api.errors)."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from backend.api.schemas import CalibrationFromRun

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
    "409": "conflicts with the live run",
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
}


def _codes(method: str, path: str) -> list[str]:
    codes = ["400", "401", "503"]
    if method in MUTATING:
        codes += ["403", "413", "415"]
    if "{" in path:
        codes.append("404")
    return codes + list(EXTRA.get((method, path), ()))


def document(app: FastAPI) -> dict[str, Any]:
    schema = get_openapi(title=app.title, version=app.version, routes=app.routes)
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
    return schema


def install(app: FastAPI) -> None:
    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = document(app)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
