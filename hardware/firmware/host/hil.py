"""Build and run the hardware-in-the-loop harness: the Mega 2560 firmware on simavr.

`build_hil()` compiles hardware/firmware/hil/ (C++ against Debian's libsimavr, with the
emulator's bellow plant, the firmware core's frame parser and the main loop, pty and options
the emulator shares, hostrun/) into build/antrum-hil;
`firmware_elf()` is the sketch's .elf from hardware/firmware/build_avr.sh (what `make
firmware-avr` builds), rebuilt when a source is newer, or its debug build with the timing marks
(`probes=True`, in build/avr-probes); `HilProcess` runs the harness on an .elf like
`EmulatorProcess` runs the emulator (pty path on the first stdout line, events on stderr);
`hil_main` is the `antrum hil` command.
"""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
from pathlib import Path
from typing import IO

from hardware.firmware.host.launcher import (
    FIRMWARE_DIR,
    HostProcess,
    LaunchError,
    build_dir,
    build_host_program,
    command_main,
    is_fresh,
)

BINARY_NAME = "antrum-hil"
SIMAVR_INCLUDE = Path("/usr/include/simavr")
AVR_LIBC_INCLUDE = Path("/usr/lib/avr/include")
PACKAGES = "simavr libsimavr-dev libsimavrparts1 gcc-avr avr-libc arduino-core-avr"
INSTALL = f"apt-get install -y {PACKAGES}"
BUILD_SCRIPT = FIRMWARE_DIR / "build_avr.sh"
PROBES_DEFINE = "-DANTRUM_HIL_PROBES"
#: The emulator configured as the board the harness runs: the sketch's stream rate and no
#: pressure sensor (board.h, make_config), its valves' PWM steps through PwmValves' duty map,
#: and the VCNL4040's new reading every 5 ms at the sketch's PS_CONF (duty 1/40, 1T). Not
#: modelled: the five channels read one after the other (about 0.6 ms apart).
BOARD_EMULATOR_FLAGS = (
    "--stream-hz", "100", "--no-pressure-sensor", "--board-valves", "--prox-period-ms", "5",
)  # fmt: skip


class HilError(LaunchError):
    """The harness or the firmware could not be built or started; the message says why and,
    when a package is missing, how to install it."""


def _hil_sources() -> list[Path]:
    core = FIRMWARE_DIR / "core"
    return sorted(
        [
            *(FIRMWARE_DIR / "hil").glob("*.cpp"),
            *(FIRMWARE_DIR / "hil").glob("*.h"),
            FIRMWARE_DIR / "emulator" / "plant.cpp",
            FIRMWARE_DIR / "emulator" / "plant.h",
            *(core / name for name in ("protocol.cpp", "cobs.cpp", "crc16.cpp")),
            *core.glob("*.h"),
            FIRMWARE_DIR / "antrum" / "hil_probes.h",
            FIRMWARE_DIR / "antrum" / "valve_pins.h",
        ]
    )


def build_hil(*, force: bool = False) -> Path:
    """Path of an up-to-date harness binary, compiling it first if needed (~15 s)."""
    needed = (SIMAVR_INCLUDE / "sim_avr.h", AVR_LIBC_INCLUDE / "avr" / "iom2560.h")
    missing = [p for p in needed if not p.exists()]
    if missing:
        raise HilError(f"{', '.join(map(str, missing))} missing: {INSTALL}")
    flags = [
        *(f"-I{FIRMWARE_DIR / sub}" for sub in ("core", "emulator", "antrum")),
        # simavr's headers as system headers (their own warnings are not ours); avr-libc's
        # after the host's, so only <avr/iom2560.h> (hil/m2560.h) comes from there.
        "-isystem",
        str(SIMAVR_INCLUDE),
        "-idirafter",
        str(AVR_LIBC_INCLUDE),
        "-lsimavr",
    ]
    return build_host_program(
        BINARY_NAME, _hil_sources(), flags, force=force, what="HIL harness", error=HilError
    )


def _firmware_sources() -> list[Path]:
    dirs = (FIRMWARE_DIR / "core", FIRMWARE_DIR / "antrum")
    found = (p for d in dirs for pattern in ("*.cpp", "*.h", "*.ino") for p in d.glob(pattern))
    return [*sorted(found), BUILD_SCRIPT]


def firmware_elf(*, probes: bool = False) -> Path:
    """The sketch's .elf for the Mega 2560, built with build_avr.sh when missing or stale:
    build/avr/antrum.elf (the production build of `make firmware-avr`), or with `probes` the
    debug build with the HIL timing marks in build/avr-probes/antrum.elf."""
    out = build_dir() / ("avr-probes" if probes else "avr")
    elf = out / "antrum.elf"
    if is_fresh(elf, _firmware_sources()):
        return elf
    with open(build_dir() / ".avr-build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if is_fresh(elf, _firmware_sources()):
            return elf
        env = {**os.environ, "ANTRUM_DEFINES": PROBES_DEFINE if probes else ""}
        result = subprocess.run(
            ["bash", str(BUILD_SCRIPT), str(out)],
            capture_output=True,
            text=True,
            env=env,
            check=False,
            timeout=300,
        )
    if result.returncode == 2:
        raise HilError(f"the AVR toolchain is missing ({INSTALL}):\n{result.stderr[-2000:]}")
    if result.returncode != 0:
        raise HilError(f"building the firmware failed:\n{(result.stdout + result.stderr)[-4000:]}")
    return elf


class HilProcess(HostProcess):
    """A running harness with the firmware `elf` (default: the production build)."""

    what = "HIL harness"
    error = HilError

    def __init__(
        self,
        binary: Path | None = None,
        elf: Path | None = None,
        *,
        echo: IO[str] | None = None,
    ) -> None:
        super().__init__(binary, echo=echo)
        self._elf = elf

    def _build(self) -> Path:
        return build_hil()

    def _command(self, flags: tuple[str, ...]) -> list[str]:
        if "--elf" in flags:
            return super()._command(flags)
        return super()._command(("--elf", str(self._elf or firmware_elf()), *flags))


def hil_main(argv: list[str] | None = None) -> int:
    """`antrum hil [flags]`: build the harness and the firmware if needed, start it on the
    production .elf (or `--elf PATH`), print the pty path first, run until Ctrl-C.

    Flags go to the harness unchanged (`--help` lists them); its events go to stderr.
    """
    args = list(sys.argv[1:] if argv is None else argv)

    def launch(binary: Path, flags: list[str]) -> tuple[HostProcess, list[str]]:
        elf = None if "--elf" in flags else firmware_elf(probes="--probes" in flags)
        return HilProcess(binary, elf, echo=sys.stderr), [a for a in flags if a != "--probes"]

    note = (
        "antrum hil [--probes] [flags]: --probes runs the debug build with the timing marks "
        "(bench/bench_hil.py); without --elf, the .elf of make firmware-avr"
    )
    return command_main("hil", args, build_hil, launch, help_note=note)


def main() -> int:
    """`python -m hardware.firmware.host.hil --build`: build both and print their paths
    (make hil)."""
    if sys.argv[1:] == ["--build"]:
        try:
            print(build_hil())
            print(firmware_elf())
        except HilError as exc:
            print(exc, file=sys.stderr)
            return 1
        return 0
    return hil_main()


if __name__ == "__main__":
    raise SystemExit(main())
