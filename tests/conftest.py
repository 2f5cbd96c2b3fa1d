"""Shared pytest options: `--rig-port` points hardware tests at a real Arduino. Tests marked
`alone` (pyproject's markers) fail at once on an xdist worker instead of running beside others:
`make test` runs them in a second pytest without -n."""

from __future__ import annotations

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--rig-port",
        action="store",
        default=None,
        help="serial port of a real Antrum Arduino; tests marked `rig` are skipped without it",
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--rig-port"):
        return
    skip = pytest.mark.skip(reason="needs a real rig: pass --rig-port PORT")
    for item in items:
        if "rig" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def rig_port(request: pytest.FixtureRequest) -> str:
    port = request.config.getoption("--rig-port")
    assert port, "rig tests run only with --rig-port"
    return str(port)


def pytest_runtest_setup(item: pytest.Item) -> None:
    if "alone" in item.keywords and hasattr(item.config, "workerinput"):  # an xdist worker
        pytest.fail(
            "marked alone (its bounds are on wall time, or it rebuilds a shared file): run it "
            "without -n, as `make test` does (pytest -m alone)",
            pytrace=False,
        )
