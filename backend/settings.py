"""Service settings: one `Settings` class, read once at start-up and passed down as plain values.

Every field can be set by an `ANTRUM_<FIELD>` environment variable or a `.env` file in the working
directory; `antrum serve` flags override both.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from backend.runconfig.model import LOOP_BELLOW, MAX_RATE_HZ, MIN_RATE_HZ
from backend.runconfig.suspension import policy_fields
from controller.laws.design import DEFAULT_RATE_HZ
from loop.closed_loop import DEFAULT_FORCE_LIMIT_N

LOOPBACK_NAMES = ("localhost",)


class Settings(BaseSettings):
    """Service configuration (SI units; ports are TCP ports, 0 disables the 3D view).

    worker_rt_priority: SCHED_FIFO priority of the worker during real-time runs (0: normal
    scheduling); it takes effect only where the OS permits it (CAP_SYS_NICE or an rtprio limit).
    With api_token set the 3D view (viser, which cannot check a token) binds to 127.0.0.1.
    """

    model_config = SettingsConfigDict(
        env_prefix="ANTRUM_", env_file=".env", env_file_encoding="utf-8", extra="ignore"
    )

    rig: Literal["sim", "serial"] = "sim"
    serial_port: str | None = None
    database_url: str = "sqlite:///data/antrum.db"
    host: str = "127.0.0.1"
    http_port: int = Field(default=8000, ge=1, le=65535)
    viser_port: int = Field(default=8080, ge=0, le=65535)
    rate_hz: float = Field(default=DEFAULT_RATE_HZ, ge=MIN_RATE_HZ, le=MAX_RATE_HZ)
    force_limit_n: float = Field(default=DEFAULT_FORCE_LIMIT_N, gt=0, le=50)
    pressure_min_pa: float = Field(default=LOOP_BELLOW.pressure_min_pa, ge=-101_325, lt=0)
    pressure_max_pa: float = Field(default=LOOP_BELLOW.pressure_max_pa, gt=0, le=1e6)
    #: The sensing-to-actuation delay the controller assumes (s); unset: what the rig declares.
    control_delay_s: float | None = Field(default=None, ge=0, le=1.0)
    api_token: str | None = None
    stream_hz: float = Field(default=20.0, ge=10, le=1000)
    sample_batch: int = Field(default=64, ge=1, le=100_000)
    seed: int = 1
    worker_rt_priority: int = Field(default=10, ge=0, le=99)
    cors_origins: list[str] = Field(default_factory=list)
    #: Host names besides the bind host, localhost, 127.0.0.1 and ::1 that clients may use.
    allowed_hosts: list[str] = Field(default_factory=list)
    #: With a token set, GETs from loopback clients still need none.
    open_reads_on_loopback: bool = False
    #: Largest request body accepted (a calibration CSV upload); larger is a 413.
    upload_max_bytes: int = Field(default=10_000_000, ge=1_000, le=1_000_000_000)
    #: Largest JSON body of any other request (a run, a study spec); larger is a 413, unread.
    json_body_max_bytes: int = Field(default=262_144, ge=1_024, le=100_000_000)
    #: Largest run accepted, in control steps (duration_s x rate_hz); larger is a 422.
    sample_budget_steps: int = Field(default=3_600_000, ge=1, le=100_000_000)
    #: A lab's Dask scheduler for studies (tcp://host:8786); unset: a LocalCluster of
    #: study_workers processes on this machine.
    dask_scheduler: str | None = None
    study_workers: int = Field(default=2, ge=1, le=256)
    #: Longest study accepted (s), by its expected run time on study_workers workers at this
    #: machine's measured batch speed (backend.studies.estimate: 43,500 point-steps per CPU-s
    #: at 18 Hz, 2,100 simulated s per CPU-s for 280 s points); a longer one is a 422 that
    #: gives its estimate. 15 min: on 2 workers at 18 Hz, 10,000 points of 280 s (50 M
    #: point-steps) are expected in 11 min, 99,001 of them (499 M) in 1.8 h.
    study_max_s: float = Field(default=900.0, ge=10, le=7 * 86_400)
    #: After a restart, a queue that was running starts again on its own (off: it waits for
    #: POST /api/queue/start, so a restart never starts the rig unless the lab opted in).
    queue_resume: bool = False
    #: Ended queue items kept (the oldest are trimmed beyond it).
    queue_history_max: int = Field(default=1000, ge=1, le=1_000_000)
    #: Apprise URLs the lab is notified at (e-stops, aborted runs, holds waiting for the
    #: operator, the queue's end): ANTRUM_NOTIFY_URLS='["ntfy://lab-antrum", "mailto://..."]'.
    notify_urls: list[str] = Field(default_factory=list, max_length=50)
    #: The lab's suspension policy under every run (a run's own fields go over it): when a lost
    #: link, a failed sensor, a supply fault or a soft force holds the rig safe, and how long
    #: before it resumes or aborts; ANTRUM_SUSPENSION='{"max_hold_s": 900, "resume_after_s": 5}'.
    suspension: dict[str, Any] = Field(default_factory=dict)

    @field_validator("suspension", mode="before")
    @classmethod
    def _suspension(cls, value: Any) -> dict[str, Any]:
        """The fields the lab set, checked as a request's `suspension` is (only those: the
        rest stay SuspensionConfig's defaults)."""
        return policy_fields(value)

    @model_validator(mode="after")
    def _check(self) -> Settings:
        if self.rig == "serial" and not self.serial_port:
            raise ValueError(
                "serial_port: rig 'serial' needs ANTRUM_SERIAL_PORT (or --serial-port)"
            )
        if self.api_token is not None and not self.api_token.strip():
            raise ValueError("api_token: must not be empty; unset it to run without a token")
        return self

    @property
    def view_host(self) -> str:
        """Where the 3D view binds: viser cannot check a token, so with one set, loopback."""
        return "127.0.0.1" if self.api_token is not None else self.host


def is_loopback(host: str) -> bool:
    """True for localhost, 127.0.0.0/8 and ::1 (the only hosts allowed without a token)."""
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind(host: str, api_token: str | None) -> None:
    """Raise ValueError when binding to `host` would expose the rig without a token."""
    if api_token is None and not is_loopback(host):
        raise ValueError(
            f"refusing to bind to {host!r} without an API token: anyone on the network could "
            "drive the rig. Set ANTRUM_API_TOKEN (clients then send 'Authorization: Bearer "
            "<token>') or bind to 127.0.0.1"
        )


def sqlite_path(database_url: str) -> Path | None:
    """The file of a `sqlite:///path` URL (None for in-memory or other databases)."""
    prefix = "sqlite:///"
    if not database_url.startswith(prefix):
        return None
    rest = database_url[len(prefix) :].split("?", 1)[0]
    if rest in ("", ":memory:"):
        return None
    return Path(rest)


def ensure_database_folder(database_url: str) -> None:
    """Create the folder of an SQLite database file if it does not exist yet."""
    path = sqlite_path(database_url)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
