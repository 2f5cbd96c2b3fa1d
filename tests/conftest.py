"""The fixtures every test folder shares (the helpers they use are in tests/support/, on the
path through pyproject's `pythonpath`):

- `engine`: a migrated SQLite database of the module's own (`stored.new_run` makes its runs);
- `service` (one server for a module) and `service_factory` (servers a test starts itself), both
  `harness.Service`: the real `antrum serve` and its worker on a temporary database;
- `emulator_binary`, `start_emulator`, `emulator`: the host-built firmware on a pty;
- `hil_binary`, `production_elf`, `start_hil`: the Mega 2560 build on simavr (hardware in the loop);
- `--rig-port` points the tests marked `rig` at a real Arduino (skipped without it);
- a test marked `alone` (pyproject's markers) fails at once on an xdist worker instead of
  running beside others: `make test` runs them in a second pytest without -n.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.register_assert_rewrite("harness", "stored", "hil_support", "schemathesis_run")

from harness import Service, ServiceFactory, StartEmulator  # noqa: E402
from hil_support import StartHil  # noqa: E402
from sqlalchemy import Engine  # noqa: E402
from stored import migrated_engine  # noqa: E402

from hardware.firmware.host.emulator import EmulatorProcess, build_emulator  # noqa: E402
from hardware.firmware.host.hil import HilProcess, build_hil, firmware_elf  # noqa: E402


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


@pytest.fixture(scope="module")
def engine(tmp_path_factory: pytest.TempPathFactory) -> Engine:
    """A migrated database shared by a module's tests (each test makes its own runs)."""
    return migrated_engine(tmp_path_factory.mktemp("db") / "antrum.db")


@pytest.fixture
def service_factory(tmp_path: Path) -> Iterator[ServiceFactory]:
    """`service_factory(env=..., db_name=...)` starts a server; all are stopped afterwards."""
    started: list[Service] = []

    def make(env: dict[str, str] | None = None, db_name: str = "antrum.db") -> Service:
        service = Service(tmp_path / db_name, env).start()
        started.append(service)
        return service

    yield make
    for service in started:
        service.close()


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """One server shared by a module's tests (each test makes its own runs)."""
    svc = Service(tmp_path_factory.mktemp("service") / "antrum.db").start()
    yield svc
    svc.close()


@pytest.fixture(scope="session")
def emulator_binary() -> Path:
    """The emulator, compiled once per test session if missing or stale."""
    return build_emulator()


@pytest.fixture
def start_emulator(emulator_binary: Path) -> Iterator[StartEmulator]:
    """`start_emulator(*flags)` runs an emulator for this test; all are stopped afterwards."""
    started: list[EmulatorProcess] = []

    def start(*flags: str) -> EmulatorProcess:
        emu = EmulatorProcess(emulator_binary).start(*flags)
        started.append(emu)
        return emu

    yield start
    for emu in started:
        emu.stop()


@pytest.fixture
def emulator(start_emulator: StartEmulator) -> EmulatorProcess:
    """An emulator with default flags (200 Hz stream, 115200-baud line, no contact)."""
    return start_emulator()


@pytest.fixture(scope="session")
def hil_binary() -> Path:
    """The harness, compiled once per test session if missing or stale."""
    return build_hil()


@pytest.fixture(scope="session")
def production_elf() -> Path:
    """build/avr/antrum.elf: the sketch as `make firmware-avr` builds it (rebuilt if stale)."""
    return firmware_elf()


@pytest.fixture
def start_hil(hil_binary: Path, production_elf: Path) -> Iterator[StartHil]:
    """`start_hil(*flags, elf=None)` runs the harness for this test; all stop afterwards."""
    started: list[HilProcess] = []

    def start(*flags: str, elf: Path | None = None) -> HilProcess:
        proc = HilProcess(hil_binary, elf or production_elf).start(*flags)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop()


def pytest_runtest_setup(item: pytest.Item) -> None:
    if "alone" in item.keywords and hasattr(item.config, "workerinput"):  # an xdist worker
        pytest.fail(
            "marked alone (its bounds are on wall time, or it rebuilds a shared file): run it "
            "without -n, as `make test` does (pytest -m alone)",
            pytrace=False,
        )
