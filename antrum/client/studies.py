"""Gain studies as handles (`client.studies.start(...)`): wait with progress, points as a
DataFrame, the Pareto front, apply the recommended (or any) candidate's gains."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from antrum.client import frames, run_ops, study_ops
from antrum.client.calls import AsyncDriver, Driver, one
from antrum.client.progress import ProgressArg
from antrum.client.runs import AsyncRunHandle, RunHandle
from backend.api.public import GainsSentPublic, StudyPublic
from backend.studies.estimate import StudyEstimate
from backend.studies.pareto import ALL_OBJECTS
from backend.studies.spec import StudySpec

if TYPE_CHECKING:
    import pandas as pd


def _front(study: StudyPublic, group: str) -> pd.DataFrame:
    if study.summary is None:
        raise ValueError(f"study {study.id} has no summary yet: refresh() it first")
    return frames.front_frame(study.summary, group)


class StudyHandle:
    """One study: `info` is the study as last read (StudyPublic, with its summary)."""

    def __init__(self, client: Driver, info: StudyPublic) -> None:
        self.client = client
        self.info = info

    @property
    def id(self) -> int:
        return self.info.id

    def refresh(self) -> StudyPublic:
        self.info = self.client._run(one(study_ops.get_study(self.id)))
        return self.info

    def wait(self, timeout: float | None = None, progress: ProgressArg = True) -> StudyPublic:
        """Until the study has ended; a bar of its points while it runs."""
        self.info = self.client._run(study_ops.wait(self.id, timeout, progress))
        return self.info

    def points(self) -> pd.DataFrame:
        """Every point, a row each (the points.parquet export's columns)."""
        data = self.client._run(one(study_ops.points_parquet(self.id)))
        return frames.samples_frame(frames.parquet_table(data))

    def front(self, group: str = ALL_OBJECTS) -> pd.DataFrame:
        """The Pareto front of `group` (an object's name, or across objects) as last read."""
        return _front(self.info, group)

    def apply(self, candidate: int | None = None, ramp_s: float | None = None) -> GainsSentPublic:
        """A candidate's gains (default: the recommended one) to the live run, ramped in."""
        return self.client._run(one(study_ops.apply(self.id, candidate, ramp_s)))

    def stop(self) -> StudyPublic:
        self.info = self.client._run(one(study_ops.stop(self.id)))
        return self.info

    def run_of_point(self, point_index: int) -> RunHandle:
        """The point as a full stored run (simulated again the first time)."""
        made = self.client._run(one(study_ops.point_run(self.id, point_index)))
        return RunHandle(self.client, self.client._run(one(run_ops.get_run(made.run_id))))

    def delete(self) -> None:
        self.client._run(one(study_ops.delete(self.id)))


class AsyncStudyHandle:
    def __init__(self, client: AsyncDriver, info: StudyPublic) -> None:
        self.client = client
        self.info = info

    @property
    def id(self) -> int:
        return self.info.id

    async def refresh(self) -> StudyPublic:
        self.info = await self.client._run(one(study_ops.get_study(self.id)))
        return self.info

    async def wait(self, timeout: float | None = None, progress: ProgressArg = True) -> StudyPublic:
        self.info = await self.client._run(study_ops.wait(self.id, timeout, progress))
        return self.info

    async def points(self) -> pd.DataFrame:
        data = await self.client._run(one(study_ops.points_parquet(self.id)))
        return frames.samples_frame(frames.parquet_table(data))

    def front(self, group: str = ALL_OBJECTS) -> pd.DataFrame:
        return _front(self.info, group)

    async def apply(
        self, candidate: int | None = None, ramp_s: float | None = None
    ) -> GainsSentPublic:
        return await self.client._run(one(study_ops.apply(self.id, candidate, ramp_s)))

    async def stop(self) -> StudyPublic:
        self.info = await self.client._run(one(study_ops.stop(self.id)))
        return self.info

    async def run_of_point(self, point_index: int) -> AsyncRunHandle:
        made = await self.client._run(one(study_ops.point_run(self.id, point_index)))
        info = await self.client._run(one(run_ops.get_run(made.run_id)))
        return AsyncRunHandle(self.client, info)

    async def delete(self) -> None:
        await self.client._run(one(study_ops.delete(self.id)))


class Studies:
    """client.studies: start a study (a StudySpec, a dict like POST /api/studies' body, or its
    fields as keywords), estimate one, read them."""

    def __init__(self, client: Driver) -> None:
        self.client = client

    def start(self, spec: StudySpec | dict[str, Any] | None = None, **fields: Any) -> StudyHandle:
        body = study_ops.spec_body(spec, fields)
        return StudyHandle(self.client, self.client._run(one(study_ops.create(body))))

    def estimate(
        self, spec: StudySpec | dict[str, Any] | None = None, **fields: Any
    ) -> StudyEstimate:
        body = study_ops.spec_body(spec, fields)
        return self.client._run(one(study_ops.estimate(body)))

    def get(self, study_id: int) -> StudyHandle:
        return StudyHandle(self.client, self.client._run(one(study_ops.get_study(study_id))))

    def list(self, offset: int = 0, limit: int = 100) -> pd.DataFrame:
        answer = self.client._run(one(study_ops.listing(offset, limit)))
        return frames.records_frame(
            [s.model_dump(exclude={"summary", "spec"}) for s in answer.data]
        )


class AsyncStudies:
    def __init__(self, client: AsyncDriver) -> None:
        self.client = client

    async def start(
        self, spec: StudySpec | dict[str, Any] | None = None, **fields: Any
    ) -> AsyncStudyHandle:
        body = study_ops.spec_body(spec, fields)
        return AsyncStudyHandle(self.client, await self.client._run(one(study_ops.create(body))))

    async def estimate(
        self, spec: StudySpec | dict[str, Any] | None = None, **fields: Any
    ) -> StudyEstimate:
        body = study_ops.spec_body(spec, fields)
        return await self.client._run(one(study_ops.estimate(body)))

    async def get(self, study_id: int) -> AsyncStudyHandle:
        found = await self.client._run(one(study_ops.get_study(study_id)))
        return AsyncStudyHandle(self.client, found)

    async def list(self, offset: int = 0, limit: int = 100) -> pd.DataFrame:
        answer = await self.client._run(one(study_ops.listing(offset, limit)))
        return frames.records_frame(
            [s.model_dump(exclude={"summary", "spec"}) for s in answer.data]
        )
