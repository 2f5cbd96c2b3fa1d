"""GET /api/health and /api/status: loop state, achieved rate, jitter, rig connection."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from backend.api.deps import ManagerDep, SettingsDep
from backend.api.public import API_VERSION
from backend.api.schemas import StatusPublic
from backend.settings import Settings

router = APIRouter(tags=["status"])

#: Settings a client must not see: the token itself, and a database URL that may hold a password.
SECRET_SETTINGS = frozenset({"api_token", "database_url"})


def public_settings(settings: Settings) -> dict[str, Any]:
    """The service's settings as they are (the one Settings object, JSON values), without the
    secrets; `auth` says whether requests need the token."""
    public = settings.model_dump(mode="json", exclude=set(SECRET_SETTINGS))
    return {**public, "auth": settings.api_token is not None}


@router.get("/health")
def health() -> dict[str, str]:
    return {"status": "ok"}


@router.get("/status", response_model=StatusPublic)
def status(request: Request, manager: ManagerDep, settings: SettingsDep) -> StatusPublic:
    info = manager.status()
    loop = info["loop"]
    return StatusPublic(
        api_version=API_VERSION,
        state=loop.get("state", "unknown") if info["worker_alive"] else "worker-down",
        rig=loop.get("rig"),
        viser_url=request.app.state.viser_url,
        stream_clients=manager.hub.n_clients,
        settings=public_settings(settings),
        **info,
    )
