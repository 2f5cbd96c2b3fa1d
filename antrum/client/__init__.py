"""antrum.client: the Antrum lab service from Python scripts and notebooks.

`Client` (blocking) and `AsyncClient` (asyncio) have the same methods; both read the service's
address and token from ANTRUM_URL and ANTRUM_API_TOKEN unless given. Answers are the server's
own models (backend.api.public, backend.api.schemas), tables are pandas DataFrames (pandas is
optional: the Arrow methods need only pyarrow). It imports httpx, pydantic, pyarrow,
websockets (for `live`) and the server's pure model modules, never FastAPI, uvicorn,
SQLModel/SQLAlchemy, viser or dask (tests/unit/test_layering.py checks it).
"""

from antrum.client.client import AsyncClient, Client, VersionReport
from antrum.client.errors import (
    AntrumError,
    AuthFailed,
    Conflict,
    JobFailed,
    NotFound,
    RequestRefused,
    RunAlreadyLive,
    ServerError,
    ServiceUnreachable,
    VersionMismatch,
)
from antrum.client.live import LiveSample
from antrum.client.run_ops import ExportedFile
from antrum.client.runs import AsyncRunHandle, RunHandle
from antrum.client.studies import AsyncStudyHandle, StudyHandle
from antrum.client.transport import Retry
from backend.api.public import API_VERSION

__all__ = [
    "API_VERSION",
    "AntrumError",
    "AsyncClient",
    "AsyncRunHandle",
    "AsyncStudyHandle",
    "AuthFailed",
    "Client",
    "Conflict",
    "ExportedFile",
    "JobFailed",
    "LiveSample",
    "NotFound",
    "RequestRefused",
    "Retry",
    "RunAlreadyLive",
    "RunHandle",
    "ServerError",
    "ServiceUnreachable",
    "StudyHandle",
    "VersionMismatch",
    "VersionReport",
]
