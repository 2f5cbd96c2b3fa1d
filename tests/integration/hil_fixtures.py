"""Fixtures for the hardware-in-the-loop tests: the Mega 2560 .elf of `make firmware-avr` on
simavr behind a pty (hardware/firmware/host/hil.py). Helpers to read what it did: hil_support.py."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from hil_support import StartHil

from hardware.firmware.host.hil import HilProcess, build_hil, firmware_elf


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
