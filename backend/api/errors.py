"""Map domain errors to HTTP statuses: ValueError 422, RunConflictError 409, worker gone 503."""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from backend.services.run_manager import RunConflictError
from backend.services.worker_handle import WorkerGoneError


def install(app: FastAPI) -> None:
    @app.exception_handler(RunConflictError)
    async def conflict(_request: Request, exc: RunConflictError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=409)

    @app.exception_handler(WorkerGoneError)
    async def worker_gone(_request: Request, exc: WorkerGoneError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=503)


def unprocessable(message: str) -> JSONResponse:
    return JSONResponse({"detail": message}, status_code=422)
