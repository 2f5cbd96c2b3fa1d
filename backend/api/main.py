"""The FastAPI app: `create_app(settings)` with a lifespan that migrates, starts the worker, the
sample writer and (when viser_port != 0) the 3D view, and stops them in reverse order; the
access log leaves out the page's polling (backend.api.access_log).

Routes live under /api (OpenAPI at /docs); the web UI's static files in `web/` are served at /
when `web/index.html` exists.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from types import ModuleType
from typing import Any

from fastapi import APIRouter, FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.staticfiles import StaticFiles

from backend.api import errors, openapi
from backend.api.access_log import loud_again, quiet_polling
from backend.api.guard import GuardConfig, GuardMiddleware
from backend.api.log_redaction import redact_tokens, unredact
from backend.api.methods import ApiMethodsMiddleware
from backend.api.routes import (
    alarms,
    calibrations,
    compare,
    config,
    estop,
    events,
    profiles,
    protocols,
    replay,
    runs,
    samples,
    status,
    stream,
    studies,
    twin,
)
from backend.api.routes import queue as queue_routes
from backend.db.engine import check_writable, dispose_safely, make_engine, make_writer_engine
from backend.db.migrate import REPO_ROOT, upgrade_head
from backend.heap import freeze_long_lived
from backend.notify.events import notice_for_queue
from backend.notify.notifier import KIND, Notifier
from backend.queue.runner import QueueRunner
from backend.runs.admission import Limits, service_defaults
from backend.runs.manager import RunManager
from backend.runs.stream_hub import StreamHub
from backend.settings import Settings, sqlite_path
from backend.studies import point_run
from backend.studies.service import StudyService
from backend.twin.process.pool import TwinPool
from backend.twin.service import TwinService
from backend.worker.messages import WorkerConfig

log = logging.getLogger(__name__)
WEB_DIR = REPO_ROOT / "web"


def _start_view(settings: Settings) -> tuple[Any, str | None]:
    """The viser RingView on its own port, or (None, None) when disabled or unavailable."""
    if settings.viser_port == 0:
        return None, None
    try:
        from backend.view.ring_view import RingView

        view = RingView(
            settings.view_host,
            settings.viser_port,
            page_port=settings.http_port,
            allowed_hosts=tuple(settings.allowed_hosts),
        )
        view.start()
    except Exception:  # the service runs without its 3D view rather than not at all
        log.exception("3D view could not start on port %s", settings.viser_port)
        return None, None
    return view, view.url  # the port viser bound (it moves on when one is taken)


def _journal_path(database_url: str) -> Path | None:
    path = sqlite_path(database_url)
    return None if path is None else path.with_name(path.name + ".journal")


def _manager(settings: Settings, engine: Any, hub: StreamHub, view: Any) -> RunManager:
    worker_config = WorkerConfig(
        rig=settings.rig,
        serial_port=settings.serial_port,
        pressure_min_pa=settings.pressure_min_pa,
        pressure_max_pa=settings.pressure_max_pa,
        force_limit_n=settings.force_limit_n,
        rt_priority=settings.worker_rt_priority,
    )
    return RunManager(
        engine=engine,
        writer_engine=make_writer_engine(settings.database_url),
        journal_path=_journal_path(settings.database_url),
        worker_config=worker_config,
        hub=hub,
        stream_hz=settings.stream_hz,
        batch_steps=settings.sample_batch,
        view=view,
    )


def _recorder(manager: RunManager) -> Callable[[str, int | None, dict[str, Any]], None]:
    """A notification's outcome as an event of the run it is about (stored and streamed)."""

    def record(message: str, run_id: int | None, data: dict[str, Any]) -> None:
        manager.output.on_event(t_s=None, kind=KIND, message=message, run_id=run_id, data=data)

    return record


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    settings: Settings = app.state.settings
    quiet = quiet_polling()  # here: uvicorn has configured its loggers by now
    redaction = redact_tokens()
    check_writable(settings.database_url)  # before SQLite maps anything (see its docstring)
    await asyncio.to_thread(upgrade_head, settings.database_url)
    engine = make_engine(settings.database_url)
    hub = StreamHub()
    hub.bind(asyncio.get_running_loop())
    view, viser_url = _start_view(settings)
    manager = _manager(settings, engine, hub, view)
    interrupted = manager.start()
    if interrupted:
        log.warning("runs left live by a previous server marked interrupted: %s", interrupted)
    app.state.engine, app.state.hub, app.state.manager = engine, hub, manager
    app.state.viser_url = viser_url
    pool = TwinPool()  # its process starts with the first job (or GET /api/profiles)
    app.state.twin = TwinService(engine, pool)
    db_path = sqlite_path(settings.database_url)
    app.state.limits = Limits(
        defaults=service_defaults(settings),
        sample_budget_steps=settings.sample_budget_steps,
        data_folder=None if db_path is None else db_path.parent,
    )
    app.state.studies = StudyService(
        engine, settings.database_url, settings.dask_scheduler, settings.study_workers
    )
    resumed = app.state.studies.resume()
    if resumed:
        log.warning("studies left running by a previous server resumed: %s", resumed)
    notifier = Notifier(settings.notify_urls, record=_recorder(manager))
    manager.output.notify = notifier.offer
    queue = QueueRunner(
        engine,
        manager,
        app.state.limits,
        history_max=settings.queue_history_max,
        notify=lambda about, text: notifier.offer(notice_for_queue(about, text)),
    )
    manager.estop_listeners.append(lambda: queue.halt("stopped: an emergency stop"))
    left = queue.start(resume=settings.queue_resume)
    if left:
        log.warning("queue items left running by a previous server marked interrupted: %s", left)
    app.state.queue = queue
    freeze_long_lived(collect_first=True)
    try:
        yield
    finally:
        await asyncio.to_thread(queue.close)
        await asyncio.to_thread(notifier.close)
        await asyncio.to_thread(app.state.studies.close)
        point_run.shutdown()
        await asyncio.to_thread(manager.close)
        pool.close()
        if view is not None:
            view.close()
        dispose_safely(engine)
        dispose_safely(manager.writer.engine)
        loud_again(quiet)
        unredact(redaction)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()
    app = FastAPI(title="Antrum lab service", version="0.1.0", lifespan=lifespan)
    app.state.settings = settings
    errors.install(app)
    openapi.install(app)
    api = APIRouter(prefix="/api")
    routers: tuple[ModuleType, ...] = (status, config, runs, replay, samples, events, alarms)
    routers += (estop, compare, calibrations, profiles, protocols, queue_routes, twin, studies)
    routers += (stream,)
    for module in routers:
        api.include_router(module.router)
    app.include_router(api)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["*"],
            allow_headers=["*"],
            # a script on an allowed origin reads an export's name and whether it is partial
            expose_headers=["Content-Disposition", "X-Antrum-Run-Status"],
        )
    app.add_middleware(
        GuardMiddleware,
        config=GuardConfig(
            bind_host=settings.host,
            allowed_hosts=tuple(settings.allowed_hosts),
            cors_origins=tuple(settings.cors_origins),
            api_token=settings.api_token,
            open_reads_on_loopback=settings.open_reads_on_loopback,
            json_body_max_bytes=settings.json_body_max_bytes,
            upload_max_bytes=settings.upload_max_bytes,
        ),
    )
    # outermost, added last: a method no route takes is a 405 before the guard asks for a token
    app.add_middleware(ApiMethodsMiddleware, openapi=app.openapi)
    if (WEB_DIR / "index.html").is_file():
        app.mount("/", StaticFiles(directory=Path(WEB_DIR), html=True), name="web")
    return app
