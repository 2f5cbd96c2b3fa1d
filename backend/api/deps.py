"""Shared dependencies of the routes, as `Annotated` aliases.

Those that only read `app.state` are `async def`: FastAPI runs a plain `def` dependency on the
request thread pool (40 threads, shared with every sync handler), so a route that takes one
waits for a free thread, and 64 clients reading samples held the e-stop 300 to 800 ms that way.
The e-stop's route (async, ManagerDep only) waits on no thread and no lock a request can hold.
The session stays a plain generator: opening and closing one touches the database.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Path, Request
from sqlalchemy import Engine
from sqlmodel import Session

from backend.queue.runner import QueueRunner
from backend.runconfig.model import MAX_ID
from backend.runs.admission import Limits
from backend.runs.manager import RunManager
from backend.settings import Settings
from backend.twin.service import TwinService


async def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


async def get_engine(request: Request) -> Engine:
    engine: Engine = request.app.state.engine
    return engine


def get_session(request: Request) -> Iterator[Session]:
    with Session(request.app.state.engine) as session:
        yield session


async def get_manager(request: Request) -> RunManager:
    manager: RunManager = request.app.state.manager
    return manager


async def get_twin(request: Request) -> TwinService:
    twin: TwinService = request.app.state.twin
    return twin


async def get_limits(request: Request) -> Limits:
    limits: Limits = request.app.state.limits
    return limits


async def get_queue(request: Request) -> QueueRunner:
    return request.app.state.queue


SettingsDep = Annotated[Settings, Depends(get_settings)]
EngineDep = Annotated[Engine, Depends(get_engine)]
SessionDep = Annotated[Session, Depends(get_session)]
ManagerDep = Annotated[RunManager, Depends(get_manager)]
LimitsDep = Annotated[Limits, Depends(get_limits)]
TwinDep = Annotated[TwinService, Depends(get_twin)]
QueueDep = Annotated[QueueRunner, Depends(get_queue)]

#: Row ids: positive and within SQLite's INTEGER (a bigger one is a 422, not an OverflowError).
RunId = Annotated[int, Path(ge=1, le=MAX_ID, description="a run's id")]
CalibrationId = Annotated[int, Path(ge=1, le=MAX_ID, description="a calibration's id")]
ProfileId = Annotated[int, Path(ge=1, le=MAX_ID, description="a rig profile's id")]
