"""A run as a handle (`client.start(...)`, `client.run(id)`) and the runs of a service
(`client.runs`), for the blocking Driver and, with the same methods awaited, AsyncDriver."""

from __future__ import annotations

import builtins
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, overload

import pyarrow as pa

from antrum.client import frames, run_ops
from antrum.client.calls import AsyncDriver, Driver, one
from antrum.client.progress import ProgressArg
from antrum.client.run_ops import ExportedFile
from backend.api.public import (
    EventPublic,
    GainsApplied,
    HoldContinued,
    ModeApplied,
    PauseAsked,
    RunPublic,
)

if TYPE_CHECKING:
    import pandas as pd


Wire = Literal["parquet", "json"]


def _mode_body(
    mode: str, trajectory: dict[str, Any] | None, admittance_enabled: bool | None
) -> dict[str, Any]:
    body: dict[str, Any] = {"mode": mode}
    if trajectory is not None:
        body["trajectory"] = trajectory
    if admittance_enabled is not None:
        body["admittance_enabled"] = admittance_enabled
    return body


class RunHandle:
    """One run of the service: `info` is the run as last read (RunPublic)."""

    def __init__(self, client: Driver, info: RunPublic) -> None:
        self.client = client
        self.info = info

    @property
    def id(self) -> int:
        return self.info.id

    def __repr__(self) -> str:
        return f"<run {self.id} {self.info.status} {self.info.object} {self.info.mode}>"

    def refresh(self) -> RunPublic:
        self.info = self.client._run(one(run_ops.get_run(self.id)))
        return self.info

    def wait(self, timeout: float | None = None, progress: ProgressArg = True) -> RunPublic:
        """Until the run has ended (its end stored); a bar of its steps while it runs
        (progress=False: none). TimeoutError after `timeout` s (the run goes on)."""
        self.info = self.client._run(run_ops.wait(self.id, timeout, progress))
        return self.info

    def stop(self, operator: str = "") -> RunPublic:
        self.info = self.client._run(one(run_ops.stop(self.id, operator)))
        return self.info

    def set_gains(self, **gains: Any) -> GainsApplied:
        """Live admittance gains (mass_kg, damping_n_s_per_m, stiffness_n_per_m,
        force_setpoint_n, dead_zone; a missing one takes its default), ramp_s, enabled."""
        return self.client._run(one(run_ops.set_gains(self.id, gains)))

    def set_mode(
        self,
        mode: str,
        trajectory: dict[str, Any] | None = None,
        admittance_enabled: bool | None = None,
    ) -> ModeApplied:
        body = _mode_body(mode, trajectory, admittance_enabled)
        return self.client._run(one(run_ops.set_mode(self.id, body)))

    def continue_hold(self, operator: str) -> HoldContinued:
        """Continue the hold the run's protocol waits in (Conflict when it waits in none)."""
        return self.client._run(one(run_ops.continue_hold(self.id, operator)))

    def pause(self, operator: str = "") -> PauseAsked:
        """Suspend the live run: the ring relaxes to rest and holds until `resume`."""
        return self.client._run(one(run_ops.pause(self.id, operator, resume=False)))

    def resume(self, operator: str = "") -> PauseAsked:
        """Resume a paused run at the start of the cycle it was in."""
        return self.client._run(one(run_ops.pause(self.id, operator, resume=True)))

    def arrow(
        self, t0: float | None = None, t1: float | None = None, wire: Wire = "parquet"
    ) -> pa.Table:
        """Every stored sample with t0 <= t_s <= t1 (s; None: open) as an Arrow table."""
        op = run_ops.parquet if wire == "parquet" else run_ops.json_pages
        return self.client._run(op(self.id, t0, t1))

    def samples(
        self, t0: float | None = None, t1: float | None = None, wire: Wire = "parquet"
    ) -> pd.DataFrame:
        """arrow() as a DataFrame: step, t_s, <signal>_<bellow> (the CSV export's columns)."""
        return frames.samples_frame(self.arrow(t0, t1, wire))

    def export(self, path: str | Path) -> ExportedFile:
        """The whole run streamed to `path` (.parquet or .csv), never held in memory."""
        return self.client._run(run_ops.export(self.id, Path(path)))

    def events(self) -> list[EventPublic]:
        return self.client._run(one(run_ops.events(self.id)))

    @overload
    def metrics(self, by_step: Literal[False] = False) -> dict[str, Any]: ...
    @overload
    def metrics(self, by_step: Literal[True]) -> pd.DataFrame: ...
    def metrics(self, by_step: bool = False) -> Any:
        """The run's metrics at its end (SI, bellow-averaged); by_step: a DataFrame with a
        row per protocol step (attrs: the force threshold)."""
        answer = self.client._run(one(run_ops.metrics(self.id, by_step)))
        return frames.step_metrics_frame(answer) if by_step else answer

    def replay(self, name: str = "", operator: str = "", realtime: bool = False) -> RunHandle:
        body = {"name": name, "operator": operator, "realtime": realtime}
        return RunHandle(self.client, self.client._run(one(run_ops.replay(self.id, body))))

    def difference(self, against: int | None = None) -> dict[str, Any]:
        return self.client._run(one(run_ops.difference(self.id, against)))

    def twin(self, profile: int | None = None) -> pd.DataFrame:
        """The run re-simulated on rig profile `profile`, over its measurement (attrs: NRMSE)."""
        return frames.overlay_frame(self.client._run(one(run_ops.twin(self.id, profile))))

    def delete(self) -> None:
        self.client._run(one(run_ops.delete(self.id)))


class AsyncRunHandle:
    """RunHandle's methods, awaited (AsyncDriver)."""

    def __init__(self, client: AsyncDriver, info: RunPublic) -> None:
        self.client = client
        self.info = info

    @property
    def id(self) -> int:
        return self.info.id

    def __repr__(self) -> str:
        return f"<run {self.id} {self.info.status} {self.info.object} {self.info.mode}>"

    async def refresh(self) -> RunPublic:
        self.info = await self.client._run(one(run_ops.get_run(self.id)))
        return self.info

    async def wait(self, timeout: float | None = None, progress: ProgressArg = True) -> RunPublic:
        self.info = await self.client._run(run_ops.wait(self.id, timeout, progress))
        return self.info

    async def stop(self, operator: str = "") -> RunPublic:
        self.info = await self.client._run(one(run_ops.stop(self.id, operator)))
        return self.info

    async def set_gains(self, **gains: Any) -> GainsApplied:
        return await self.client._run(one(run_ops.set_gains(self.id, gains)))

    async def set_mode(
        self,
        mode: str,
        trajectory: dict[str, Any] | None = None,
        admittance_enabled: bool | None = None,
    ) -> ModeApplied:
        body = _mode_body(mode, trajectory, admittance_enabled)
        return await self.client._run(one(run_ops.set_mode(self.id, body)))

    async def continue_hold(self, operator: str) -> HoldContinued:
        return await self.client._run(one(run_ops.continue_hold(self.id, operator)))

    async def pause(self, operator: str = "") -> PauseAsked:
        return await self.client._run(one(run_ops.pause(self.id, operator, resume=False)))

    async def resume(self, operator: str = "") -> PauseAsked:
        return await self.client._run(one(run_ops.pause(self.id, operator, resume=True)))

    async def arrow(
        self, t0: float | None = None, t1: float | None = None, wire: Wire = "parquet"
    ) -> pa.Table:
        op = run_ops.parquet if wire == "parquet" else run_ops.json_pages
        return await self.client._run(op(self.id, t0, t1))

    async def samples(
        self, t0: float | None = None, t1: float | None = None, wire: Wire = "parquet"
    ) -> pd.DataFrame:
        return frames.samples_frame(await self.arrow(t0, t1, wire))

    async def export(self, path: str | Path) -> ExportedFile:
        return await self.client._run(run_ops.export(self.id, Path(path)))

    async def events(self) -> list[EventPublic]:
        return await self.client._run(one(run_ops.events(self.id)))

    @overload
    async def metrics(self, by_step: Literal[False] = False) -> dict[str, Any]: ...
    @overload
    async def metrics(self, by_step: Literal[True]) -> pd.DataFrame: ...
    async def metrics(self, by_step: bool = False) -> Any:
        answer = await self.client._run(one(run_ops.metrics(self.id, by_step)))
        return frames.step_metrics_frame(answer) if by_step else answer

    async def replay(
        self, name: str = "", operator: str = "", realtime: bool = False
    ) -> AsyncRunHandle:
        body = {"name": name, "operator": operator, "realtime": realtime}
        return AsyncRunHandle(
            self.client, await self.client._run(one(run_ops.replay(self.id, body)))
        )

    async def difference(self, against: int | None = None) -> dict[str, Any]:
        return await self.client._run(one(run_ops.difference(self.id, against)))

    async def twin(self, profile: int | None = None) -> pd.DataFrame:
        return frames.overlay_frame(await self.client._run(one(run_ops.twin(self.id, profile))))

    async def delete(self) -> None:
        await self.client._run(one(run_ops.delete(self.id)))


class Runs:
    """client.runs: the service's runs."""

    def __init__(self, client: Driver) -> None:
        self.client = client

    def get(self, run_id: int) -> RunHandle:
        return RunHandle(self.client, self.client._run(one(run_ops.get_run(run_id))))

    def list(self, **filters: Any) -> pd.DataFrame:
        """The runs matching status=, object=, mode=, operator=, created_after=,
        created_before= (datetimes or ISO text), newest first, a row each (frames.runs_frame);
        offset=/limit= for one page, else all of them."""
        return frames.runs_frame(self.client._run(run_ops.listing(filters)))

    def public(self, **filters: Any) -> builtins.list[RunPublic]:
        """list()'s runs as the API's RunPublic models."""
        return self.client._run(run_ops.listing(filters))


class AsyncRuns:
    def __init__(self, client: AsyncDriver) -> None:
        self.client = client

    async def get(self, run_id: int) -> AsyncRunHandle:
        return AsyncRunHandle(self.client, await self.client._run(one(run_ops.get_run(run_id))))

    async def list(self, **filters: Any) -> pd.DataFrame:
        return frames.runs_frame(await self.client._run(run_ops.listing(filters)))

    async def public(self, **filters: Any) -> builtins.list[RunPublic]:
        return await self.client._run(run_ops.listing(filters))
