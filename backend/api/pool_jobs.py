"""A request that waits for a job of the twin's process (backend.twin.process.pool) without holding
a thread or the event loop: it looks at the job every POLL_S, and answers 503 when the job takes
longer than its bound or the process died (retry), 422 with the job's own error otherwise."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from fastapi import HTTPException

from backend.twin.process.pool import TwinPool

POLL_S = 0.05
#: The longest a request waits for its job: the largest calibration upload fits in about 30 s.
JOB_TIMEOUT_S = 120.0


async def run_job(
    pool: TwinPool, kind: str, fn: Callable[..., Any], *args: Any, timeout_s: float = JOB_TIMEOUT_S
) -> Any:
    """fn(*args) in the twin's process; its result."""
    job = pool.submit(kind, fn, *args)
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not job.done.is_set():
        if loop.time() > deadline:
            raise HTTPException(503, detail=f"the {kind} took longer than {timeout_s:g} s")
        await asyncio.sleep(POLL_S)
    if job.state != "done":
        died = "died" in str(job.error)
        raise HTTPException(503 if died else 422, detail=f"the {kind} failed: {job.error}")
    return job.result
