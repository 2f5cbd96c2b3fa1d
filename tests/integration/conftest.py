"""Fixtures for the serial tests: the host-built firmware emulator on a pseudo-terminal."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from hardware.firmware.host.emulator import EmulatorProcess, build_emulator

StartEmulator = Callable[..., EmulatorProcess]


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
