"""Shared dependencies of the routes, as `Annotated` aliases."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Path, Request
from sqlalchemy import Engine
from sqlmodel import Session

from backend.api.schemas import MAX_ID
from backend.services.run_config import Limits
from backend.services.run_manager import RunManager
from backend.services.twin import TwinService
from backend.settings import Settings


def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


def get_engine(request: Request) -> Engine:
    engine: Engine = request.app.state.engine
    return engine


def get_session(request: Request) -> Iterator[Session]:
    with Session(request.app.state.engine) as session:
        yield session


def get_manager(request: Request) -> RunManager:
    manager: RunManager = request.app.state.manager
    return manager


def get_twin(request: Request) -> TwinService:
    twin: TwinService = request.app.state.twin
    return twin


def get_limits(request: Request) -> Limits:
    limits: Limits = request.app.state.limits
    return limits


SettingsDep = Annotated[Settings, Depends(get_settings)]
EngineDep = Annotated[Engine, Depends(get_engine)]
SessionDep = Annotated[Session, Depends(get_session)]
ManagerDep = Annotated[RunManager, Depends(get_manager)]
LimitsDep = Annotated[Limits, Depends(get_limits)]
TwinDep = Annotated[TwinService, Depends(get_twin)]

#: Row ids: positive and within SQLite's INTEGER (a bigger one is a 422, not an OverflowError).
RunId = Annotated[int, Path(ge=1, le=MAX_ID, description="a run's id")]
CalibrationId = Annotated[int, Path(ge=1, le=MAX_ID, description="a calibration's id")]
ProfileId = Annotated[int, Path(ge=1, le=MAX_ID, description="a rig profile's id")]
