"""Build and run the pty emulator: the firmware core compiled for the host with a bellow plant.

`build_emulator()` compiles hardware/firmware/{core,emulator,hostrun}/*.cpp (the one definition
of its sources and flags: `make emulator` calls it) when the binary is missing or older than a
source; `EmulatorProcess` runs it and reads the pty path from its first stdout line;
`emulator_main` is the `antrum emulator` command. The hardware-in-the-loop harness (hil.py) builds
and runs the same way: both on launcher.py.
"""

from __future__ import annotations

import sys
from pathlib import Path

from hardware.firmware.host.launcher import (
    FIRMWARE_DIR,
    HostProcess,
    LaunchError,
    build_host_program,
    command_main,
)

BINARY_NAME = "antrum-emulator"


class EmulatorError(LaunchError):
    """The emulator could not be built or started; the message carries the compiler's or its
    own words."""


def _sources() -> list[Path]:
    found = (
        p
        for sub in ("core", "emulator")
        for pattern in ("*.cpp", "*.h")
        for p in (FIRMWARE_DIR / sub).glob(pattern)
    )
    return sorted([*found, FIRMWARE_DIR / "antrum" / "valve_pins.h"])  # --board-valves


def build_emulator(*, force: bool = False) -> Path:
    """Path of an up-to-date emulator binary, compiling it first if needed (~5 s)."""
    flags = [f"-I{FIRMWARE_DIR / 'core'}", f"-I{FIRMWARE_DIR / 'antrum'}", "-lutil", "-lm"]
    return build_host_program(BINARY_NAME, _sources(), flags, force=force, error=EmulatorError)


class EmulatorProcess(HostProcess):
    """A running emulator (`HostProcess`): `start(*flags)` returns self; `port` is its pty
    path; its events are collected."""

    what = "emulator"
    error = EmulatorError

    def _build(self) -> Path:
        return build_emulator()


def emulator_main(argv: list[str] | None = None) -> int:
    """`antrum emulator [flags]`: build if needed, start, print the pty path, run until Ctrl-C.

    Flags go to the emulator unchanged (`--help` lists them); its events are echoed to stderr.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    return command_main(
        "emulator",
        args,
        build_emulator,
        lambda binary, flags: (EmulatorProcess(binary, echo=sys.stderr), flags),
        foreground=("--help", "-h", "--self-test"),
    )


if __name__ == "__main__":
    raise SystemExit(emulator_main())
