"""POST /api/estop: vent now, from any state; the live run (if any) becomes `aborted`."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from backend.api.deps import Authorized, ManagerDep

router = APIRouter(tags=["estop"])


@router.post("/estop", dependencies=[Authorized])
def estop(manager: ManagerDep) -> dict[str, Any]:
    run_id = manager.estop()
    return {"vented": True, "aborted_run_id": run_id}
