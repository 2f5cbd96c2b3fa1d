"""POST /api/estop: vent now, from any state; the live run (if any) becomes `aborted`.

The answer says what actually happened (backend.runs.estop.EstopResult): whether the worker
confirmed the vent, or was killed because it did not (on the serial rig the firmware watchdog
then vents), how long it took, and which run was aborted. No database, no session, no lock:
the handler is async so it does not need a free thread either. `received_unix_s` is when the
handler got the request (time.time()), so a client on the same clock can measure how long its
click took to reach the server.
"""

from __future__ import annotations

import time
from typing import Any

from fastapi import APIRouter

from backend.api.deps import ManagerDep
from backend.api.public import EstopPublic

router = APIRouter(tags=["estop"])


@router.post("/estop", response_model=EstopPublic)
async def estop(manager: ManagerDep) -> dict[str, Any]:
    received_unix_s = time.time()
    result = await manager.estop()
    return {**result.public(), "received_unix_s": received_unix_s}
