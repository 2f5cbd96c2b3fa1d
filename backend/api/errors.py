"""Map domain errors to HTTP statuses: RunConflictError 409; worker gone or busy, and a
database that refuses (locked, full, read-only), 503 with what to do. Every error body is
JSON-safe: a 422 that echoes NaN, infinity, bytes or a lone surrogate from the request says
what it was instead of failing to serialise itself (which was a 500)."""

from __future__ import annotations

import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.services.run_manager import RunConflictError
from backend.services.worker_handle import WorkerBusyError, WorkerGoneError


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


def install(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def invalid(_request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [{k: v for k, v in e.items() if k != "url"} for e in exc.errors()]
        return JSONResponse({"detail": json_safe(jsonable_encoder(errors, custom_encoder={
            float: lambda x: x, bytes: lambda b: b.decode("utf-8", "backslashreplace")}))},
            status_code=422)  # fmt: skip

    @app.exception_handler(StarletteHTTPException)
    async def http_error(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
        headers = getattr(exc, "headers", None)
        return JSONResponse(
            {"detail": json_safe(exc.detail)}, status_code=exc.status_code, headers=headers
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


def unprocessable(message: str) -> JSONResponse:
    return JSONResponse({"detail": message}, status_code=422)
