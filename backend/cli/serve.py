"""`antrum serve`: the lab service (REST + stream + worker + 3D view) under uvicorn."""

from __future__ import annotations

import argparse
import faulthandler
import sys
from typing import Any

from backend.cli.ports import PortTakenError, check_ports
from backend.settings import Settings, check_bind
from backend.worker.scheduling import raise_priority

SERVER_NICE = -5


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default=None, help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="HTTP port (default 8000)")
    p.add_argument("--viser-port", type=int, default=None, help="3D view port; 0 disables it")
    p.add_argument("--database-url", default=None, help="default sqlite:///data/antrum.db")
    p.add_argument("--rig", choices=("sim", "serial"), default=None)
    p.add_argument("--serial-port", default=None, help="serial port of the real rig")


def settings_from_args(args: argparse.Namespace) -> Settings:
    """Settings from the environment / .env, each given flag overriding its field."""
    overrides: dict[str, Any] = {
        "host": args.host,
        "http_port": args.port,
        "viser_port": args.viser_port,
        "database_url": args.database_url,
        "rig": args.rig,
        "serial_port": args.serial_port,
    }
    base = Settings()
    merged = base.model_dump() | {k: v for k, v in overrides.items() if v is not None}
    return Settings(**merged)


def serve_main(args: argparse.Namespace) -> int:
    import uvicorn

    from backend.api.main import create_app
    from backend.db import owner
    from backend.db.engine import StorageNotWritableError, check_writable

    try:
        settings = settings_from_args(args)
        check_bind(settings.host, settings.api_token)
        check_ports(settings.host, settings.http_port, settings.viser_port, settings.view_host)
        check_writable(settings.database_url)
        # held until this process ends (the kernel drops it then, a SIGKILL included)
        owner.hold(settings.database_url)
    except (
        ValueError,
        OSError,
        StorageNotWritableError,
        PortTakenError,
        owner.DatabaseInUseError,
    ) as exc:
        print(f"antrum serve: {exc}", file=sys.stderr)
        return 2
    # A fatal signal (SIGBUS from a mapped file, SIGSEGV) prints every thread's traceback to
    # stderr instead of killing the server without a word.
    faulthandler.enable(all_threads=True)
    # The event loop answers the e-stop; a thread serialising a large response holds the GIL
    # for up to the switch interval each time the loop wants it back (5 ms by default, once per
    # await). 1 ms keeps the e-stop's answer short under read load at a small cost in throughput.
    sys.setswitchinterval(0.001)
    # Ahead of the clients and other programs on the machine, behind the worker (nice -10 and
    # SCHED_FIFO while a run is paced): where permitted (root or CAP_SYS_NICE), else unchanged.
    raise_priority(SERVER_NICE)
    app = create_app(settings)
    uvicorn.run(app, host=settings.host, port=settings.http_port, log_level="info")
    return 0
