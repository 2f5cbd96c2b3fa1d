"""POST /api/estop: vent now, from any state; the live run (if any) becomes `aborted`.

The answer says what actually happened (backend.services.estop.EstopResult): whether the worker
confirmed the vent, or was killed because it did not (on the serial rig the firmware watchdog
then vents), how long it took, and which run was aborted. No database, no session, no lock:
the handler is async so it does not need a free thread either.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from backend.api.deps import ManagerDep

router = APIRouter(tags=["estop"])


@router.post("/estop")
async def estop(manager: ManagerDep) -> dict[str, Any]:
    result = await manager.estop()
    return result.public()
