"""Rig profiles (`client.profiles`): identify a stored run as one, following the twin's job
with progress, read and compare them; a run's twin overlay is `run.twin(profile)`."""

from __future__ import annotations

import builtins
import time
from typing import Any

from antrum.client.calls import AsyncDriver, Driver, Op, Sleep, get, one, send
from antrum.client.errors import JobFailed
from antrum.client.progress import Progress, ProgressArg
from backend.api.public import JobPublic, RigProfilePublic

POLL_S = 0.1


def follow(job: JobPublic, timeout_s: float | None, progress: ProgressArg) -> Op[JobPublic]:
    """Poll a twin job until it is done (its answer) or failed (JobFailed, with its error)."""
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    bar = Progress(progress, f"{job.kind} {job.id}", "%")
    try:
        while job.state not in ("done", "failed"):
            bar.update(100 * job.progress, 100)
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(f"job {job.id} is still {job.state} after {timeout_s} s")
            yield Sleep(POLL_S)
            job = yield get("/api/jobs/{job_id}", job_id=job.id)
        bar.close(job.state)
    finally:
        bar.close()
    if job.state == "failed":
        raise JobFailed(f"{job.kind} failed: {job.error}")
    return job


def identify(
    body: dict[str, Any], timeout_s: float | None, progress: ProgressArg
) -> Op[RigProfilePublic]:
    """POST /api/profiles, the job followed, then the profile it stored."""
    job = yield send("POST", "/api/profiles", body)
    done = yield from follow(job, timeout_s, progress)
    profile_id = int(done.result["profile_id"])
    return (yield get("/api/profiles/{profile_id}", profile_id=profile_id))


def _body(run: Any, name: str, notes: str) -> dict[str, Any]:
    run_id = run if isinstance(run, int) else run.id
    return {"run_id": run_id, "name": name, "notes": notes}


class Profiles:
    def __init__(self, client: Driver) -> None:
        self.client = client

    def identify(
        self,
        run: Any,
        name: str = "",
        notes: str = "",
        timeout: float | None = None,
        progress: ProgressArg = True,
    ) -> RigProfilePublic:
        """Identify a stored run (a handle or an id; best a run of mode `identify`) as a rig
        profile; waits for the twin's job with a progress bar."""
        return self.client._run(identify(_body(run, name, notes), timeout, progress))

    def get(self, profile_id: int) -> RigProfilePublic:
        return self.client._run(one(get("/api/profiles/{profile_id}", profile_id=profile_id)))

    def list(self) -> builtins.list[RigProfilePublic]:
        return self.client._run(one(get("/api/profiles")))

    def compare(self, *ids: int) -> dict[str, Any]:
        """The parameter table of the profiles `ids` (per bellow: value, source, interval)."""
        return self.client._run(one(get("/api/profiles/compare", {"ids": list(ids)})))

    def delete(self, profile_id: int) -> None:
        call = send("DELETE", "/api/profiles/{profile_id}", profile_id=profile_id)
        self.client._run(one(call))


class AsyncProfiles:
    def __init__(self, client: AsyncDriver) -> None:
        self.client = client

    async def identify(
        self,
        run: Any,
        name: str = "",
        notes: str = "",
        timeout: float | None = None,
        progress: ProgressArg = True,
    ) -> RigProfilePublic:
        return await self.client._run(identify(_body(run, name, notes), timeout, progress))

    async def get(self, profile_id: int) -> RigProfilePublic:
        call = get("/api/profiles/{profile_id}", profile_id=profile_id)
        return await self.client._run(one(call))

    async def list(self) -> builtins.list[RigProfilePublic]:
        return await self.client._run(one(get("/api/profiles")))

    async def compare(self, *ids: int) -> dict[str, Any]:
        return await self.client._run(one(get("/api/profiles/compare", {"ids": list(ids)})))

    async def delete(self, profile_id: int) -> None:
        call = send("DELETE", "/api/profiles/{profile_id}", profile_id=profile_id)
        await self.client._run(one(call))
