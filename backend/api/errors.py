"""Map domain errors to HTTP statuses: RunConflictError 409; worker gone or busy, and a
database that refuses (locked, full, read-only), 503 with what to do."""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError

from backend.services.run_manager import RunConflictError
from backend.services.worker_handle import WorkerBusyError, WorkerGoneError


def install(app: FastAPI) -> None:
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
