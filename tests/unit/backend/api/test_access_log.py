"""The access log leaves out the page's polling (successful reads of the API) and keeps the
rest: changes, every answer that is not 2xx, downloads, each load of the page (its assets are
routine reads too)."""

from __future__ import annotations

import logging

import pytest

from backend.api.access_log import QuietPolling, is_routine_read


@pytest.mark.parametrize(
    ("method", "path", "status"),
    [
        ("GET", "/api/status", 200),
        ("GET", "/api/runs/7", 200),
        ("GET", "/api/alarms?since=2026-12-25T05:00:00Z", 200),
        ("HEAD", "/api/studies/3", 200),
        ("GET", "/api/runs/7/samples?t0=1&t1=2", 200),
        ("GET", "/js/status.js", 200),
        ("GET", "/css/app.css?v=2", 200),
    ],
)
def test_a_successful_read_of_the_api_is_routine(method: str, path: str, status: int) -> None:
    assert is_routine_read(method, path, status)


@pytest.mark.parametrize(
    ("method", "path", "status"),
    [
        ("POST", "/api/runs", 201),
        ("PUT", "/api/runs/7/admittance", 200),
        ("DELETE", "/api/runs/7", 204),
        ("POST", "/api/estop", 200),
        ("GET", "/api/runs/999", 404),
        ("GET", "/api/runs/7/samples?t0=x", 422),
        ("GET", "/api/status", 500),
        ("GET", "/api/status", 503),
        ("GET", "/api/runs/7/samples.csv", 200),
        ("GET", "/api/studies/3/points.parquet?x=1", 200),
        ("GET", "/", 200),
        ("GET", "/index.html", 200),
        ("GET", "/js/status.js", 304),
        ("GET", "/js/missing.js", 404),
    ],
)
def test_everything_else_is_logged(method: str, path: str, status: int) -> None:
    assert not is_routine_read(method, path, status)


def record(msg: str, args: tuple) -> logging.LogRecord:
    return logging.LogRecord("uvicorn.access", logging.INFO, __file__, 1, msg, args, None)


def test_the_filter_reads_uvicorns_access_record() -> None:
    quiet = QuietPolling()
    line = '%s - "%s %s HTTP/%s" %d'
    assert not quiet.filter(record(line, ("127.0.0.1:5000", "GET", "/api/status", "1.1", 200)))
    assert quiet.filter(record(line, ("127.0.0.1:5000", "POST", "/api/runs", "1.1", 201)))
    assert quiet.filter(record("something else %s", ("x",)))
