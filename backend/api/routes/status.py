"""GET /api/health and /api/status: loop state, achieved rate, jitter, rig connection."""

from __future__ import annotations

from fastapi import APIRouter, Request

from backend.api.deps import ManagerDep, SettingsDep
from backend.api.schemas import StatusPublic

router = APIRouter(tags=["status"])


@router.get("/health")
def health() -> dict[str, str]:
    return {"status": "ok"}


@router.get("/status", response_model=StatusPublic)
def status(request: Request, manager: ManagerDep, settings: SettingsDep) -> StatusPublic:
    info = manager.status()
    loop = info["loop"]
    return StatusPublic(
        state=loop.get("state", "unknown") if info["worker_alive"] else "worker-down",
        rig=loop.get("rig"),
        viser_url=request.app.state.viser_url,
        stream_clients=manager.hub.n_clients,
        settings={
            "rig": settings.rig,
            "serial_port": settings.serial_port,
            "rate_hz": settings.rate_hz,
            "force_limit_n": settings.force_limit_n,
            "pressure_min_pa": settings.pressure_min_pa,
            "pressure_max_pa": settings.pressure_max_pa,
            "stream_hz": settings.stream_hz,
            "auth": settings.api_token is not None,
        },
        **info,
    )
