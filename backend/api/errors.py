"""Map domain errors to HTTP statuses: RunConflictError 409; worker gone or busy, and a
database that refuses (locked, full, read-only), 503 with what to do. Every error body is
JSON-safe: a refusal that names a lone surrogate, bytes or a non-finite number from the request
says what it was instead of failing to serialise itself (which was a 500).

Every 422 has one shape, pydantic's: `{"detail": [{"loc": [...], "msg": ..., "type": ...}]}`.
A domain refusal raised as one sentence ("admittance: mass_kg must be > 0") becomes one item
whose loc names the field the sentence starts with (["body", "admittance", "mass_kg"]) and
whose msg is the rest ("must be > 0"); pydantic's own "Value error, " prefix is dropped the same
way, so a msg is always the plain words about the field its loc names. Nothing else: pydantic's
"input" (which echoed a whole 10,000-character field, or the whole body) and "ctx" are dropped."""

from __future__ import annotations

import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.runconfig.refusal import split_sentence
from backend.runs.manager import RunConflictError
from backend.runs.worker_handle import WorkerBusyError, WorkerGoneError


def json_safe(value: Any) -> Any:
    """value with every non-finite float, undecodable text and unknown object made printable."""
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, str):
        return value.encode("utf-8", "backslashreplace").decode("utf-8")
    if isinstance(value, bytes):
        return value.decode("utf-8", "backslashreplace")
    if isinstance(value, dict):
        return {str(json_safe(k)): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if value is None or isinstance(value, bool | int):
        return value
    return json_safe(str(value))


_PREFIXES = ("Value error, ", "Assertion failed, ")


def field_error(loc: list[Any], msg: str, kind: str) -> dict[str, Any]:
    """One item of a 422's detail: loc extended by the field the msg names, msg plain."""
    for prefix in _PREFIXES:
        msg = msg.removeprefix(prefix)
    path, words = split_sentence(msg)
    return {"loc": [*loc, *path], "msg": words, "type": kind}


def plain_words(item: dict[str, Any]) -> str:
    """pydantic's msg of an item, or plainer words where its own say too little: a body that
    is not JSON says where and why, a list too short or long says its size, a number too large
    for a float says so (pydantic: "Input should be a valid number"), and a NaN refused by a
    bound says it is not a number (pydantic: "less than or equal to 1000000")."""
    kind, ctx, loc = item.get("type"), item.get("ctx") or {}, list(item.get("loc", []))
    if kind == "json_invalid":
        at = f" at character {loc[-1]}" if loc and isinstance(loc[-1], int) else ""
        return f"the body is not valid JSON: {ctx.get('error', 'it cannot be parsed')}{at}"
    if kind in ("too_short", "too_long") and "actual_length" in ctx:
        bound = ctx.get("min_length" if kind == "too_short" else "max_length")
        least = "at least" if kind == "too_short" else "at most"
        return f"needs {least} {bound} item(s), got {ctx['actual_length']}"
    value = item.get("input")
    if kind == "float_type" and isinstance(value, int) and not isinstance(value, bool):
        return f"is too large for a number: {len(str(abs(value)))} digits (at most about 1.8e308)"
    if kind in _BOUND_KINDS and _is_nan(value):  # nan compares false with every bound
        return f"must be a number, got {value!r}"
    return str(item.get("msg", ""))


_BOUND_KINDS = ("greater_than", "greater_than_equal", "less_than", "less_than_equal")


def _is_nan(value: Any) -> bool:
    """A NaN as given: the float (a JSON body's NaN) or the text of a query ("nan", "NaN")."""
    try:
        return isinstance(value, float | str) and math.isnan(float(value))
    except ValueError:
        return False


def _counted_again(item: dict[str, Any], detail: list[dict[str, Any]]) -> bool:
    """A list's "too short" that only counts its own refused items (pydantic counts the valid
    ones: a list of one bad step is also "needs at least 1 item(s), got 0")."""
    if item.get("type") != "too_short":
        return False
    loc = list(item.get("loc", []))
    return any(list(o.get("loc", []))[: len(loc)] == loc and o is not item for o in detail)


def refusal_items(detail: Any, method: str) -> list[dict[str, Any]]:
    """A 422's detail in the one shape (module docstring); a sentence is about the body of a
    request that has one, else about its query."""
    if isinstance(detail, list):  # pydantic's items lose "input" and "ctx": no echo of the body
        return [
            field_error(list(item.get("loc", [])), plain_words(item),
                        str(item.get("type", "value_error")))
            for item in detail
            if not _counted_again(item, detail)
        ]  # fmt: skip
    where = "body" if method in ("POST", "PUT", "PATCH") else "query"
    return [field_error([where], str(detail), "value_error")]


def install(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        # items keep loc, msg and type only: json_safe is left for a lone surrogate in them
        items = refusal_items(list(exc.errors()), request.method)
        return JSONResponse({"detail": json_safe(items)}, status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        headers = getattr(exc, "headers", None)
        detail: Any = exc.detail
        if exc.status_code == 422:
            detail = refusal_items(detail, request.method)
        return JSONResponse(
            {"detail": json_safe(detail)}, status_code=exc.status_code, headers=headers
        )

    @app.exception_handler(RunConflictError)
    async def conflict(_request: Request, exc: RunConflictError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=409)

    @app.exception_handler(WorkerGoneError)
    async def worker_gone(_request: Request, exc: WorkerGoneError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=503)

    @app.exception_handler(WorkerBusyError)
    async def worker_busy(_request: Request, exc: WorkerBusyError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=503)

    @app.exception_handler(OperationalError)
    async def database_refused(_request: Request, exc: OperationalError) -> JSONResponse:
        detail = (
            f"the database refused the request ({exc.orig}); samples of a live run are kept "
            "in the journal meanwhile. Retry when the database is writable again"
        )
        return JSONResponse({"detail": detail}, status_code=503, headers={"Retry-After": "2"})
