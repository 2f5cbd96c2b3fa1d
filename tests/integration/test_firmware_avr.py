"""The Arduino sketch builds for the board it targets (ATmega2560) and fits in it.

hardware/firmware/build_avr.sh compiles the sketch, the firmware core, the Arduino AVR core and
Wire with Debian's gcc-avr into build/avr/antrum.{elf,hex}. The sizes are read twice, from the
ELF's sections (avr-size) and by decoding the .hex records here, and must agree. A missing
toolchain fails these tests with the install line; it never skips them.
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "hardware" / "firmware"
SCRIPT = FIRMWARE_DIR / "build_avr.sh"
INSTALL = "apt-get install -y gcc-avr avr-libc arduino-core-avr"

FLASH_BYTES = 256 * 1024  # ATmega2560
BOOTLOADER_BYTES = 8 * 1024  # stk500v2 in the top 8 KiB: boards.txt's maximum_size 253952
SRAM_BYTES = 8 * 1024
EM_AVR = 83  # ELF e_machine of Atmel AVR


def _build(out_dir: Path | None = None, **env: str) -> subprocess.CompletedProcess[str]:
    """Runs the build script. Without `env` overrides, a missing toolchain (exit 2) fails the
    test with the install line; with them the caller checks the exit status itself."""
    args = ["bash", str(SCRIPT)] + ([str(out_dir)] if out_dir is not None else [])
    result = subprocess.run(
        args, capture_output=True, text=True, timeout=120, env={**os.environ, **env}
    )
    if result.returncode == 2 and not env:
        pytest.fail(f"AVR toolchain or Arduino core missing ({INSTALL}):\n{result.stderr}")
    return result


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.fail(f"{name} not found: {INSTALL}")
    return path


def _hex_image(hex_path: Path) -> dict[int, int]:
    """Intel HEX -> {address: byte}, checking every record's checksum and the end record."""
    image: dict[int, int] = {}
    base = 0
    lines = hex_path.read_text().split()
    for n, line in enumerate(lines, 1):
        assert line.startswith(":"), f"line {n}: no start code"
        raw = bytes.fromhex(line[1:])
        count, addr, kind = raw[0], int.from_bytes(raw[1:3], "big"), raw[3]
        assert len(raw) == 5 + count, f"line {n}: length {len(raw)} for count {count}"
        assert sum(raw) % 256 == 0, f"line {n}: bad checksum"
        data = raw[4:-1]
        if kind == 0x00:
            for i, b in enumerate(data):
                assert base + addr + i not in image, f"line {n}: address written twice"
                image[base + addr + i] = b
        elif kind == 0x01:
            assert n == len(lines), "end-of-file record before the end"
            return image
        elif kind == 0x02:  # extended segment address (x16)
            base = int.from_bytes(data, "big") << 4
        elif kind == 0x04:  # extended linear address (upper 16 bits)
            base = int.from_bytes(data, "big") << 16
    raise AssertionError("no end-of-file record")


def _section_sizes(elf: Path) -> dict[str, int]:
    out = subprocess.run(
        [_tool("avr-size"), "-A", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    sizes: dict[str, int] = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0].startswith(".") and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    return sizes


@pytest.mark.alone  # rebuilds build/avr, whose .elf the HIL conformance test runs
def test_sketch_builds_for_the_mega2560_and_fits() -> None:
    result = _build()
    assert result.returncode == 0, result.stdout + result.stderr
    out_dir = FIRMWARE_DIR / "build" / "avr"
    elf, hex_path = out_dir / "antrum.elf", out_dir / "antrum.hex"
    assert hex_path.is_file() and elf.is_file()
    # 32-bit little-endian ELF for AVR, not a host binary built by mistake.
    header = elf.read_bytes()[:20]
    assert header[:4] == b"\x7fELF" and header[4] == 1 and header[5] == 1
    assert struct.unpack_from("<H", header, 18)[0] == EM_AVR

    sizes = _section_sizes(elf)
    flash = sizes[".text"] + sizes.get(".data", 0)  # .data's initial values live in flash
    ram = sizes.get(".data", 0) + sizes.get(".bss", 0) + sizes.get(".noinit", 0)
    image = _hex_image(hex_path)
    usable = FLASH_BYTES - BOOTLOADER_BYTES
    print(
        f"\nAVR build: flash {flash} B of {usable} B usable, static RAM {ram} B of {SRAM_BYTES} B"
    )
    print(result.stdout.strip())
    # The .hex is exactly the ELF's flash image, contiguous from the reset vector at 0.
    assert len(image) == flash
    assert min(image) == 0 and max(image) == flash - 1
    assert flash < FLASH_BYTES and flash <= FLASH_BYTES - BOOTLOADER_BYTES
    assert ram < SRAM_BYTES

    # What the sketch needs made it into the image: the core's state machine, the board's
    # setup/loop, and the USART0 receive and TWI interrupt handlers of Serial and Wire.
    symbols = subprocess.run(
        [_tool("avr-nm"), "-C", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    needed = ["antrum::Device::tick()", "antrum::Device::on_bytes(", " setup", " loop", " main"]
    for name in [*needed, " __vector_25", " __vector_39"]:
        assert name in symbols, f"{name.strip()} missing from antrum.elf"


@pytest.mark.parametrize("victim", ["core/crc16.cpp", "antrum/antrum.ino"], ids=["core", "sketch"])
def test_a_warning_in_our_code_fails_the_build(tmp_path: Path, victim: str) -> None:
    """-Wall -Wextra -Werror reach both the core and the sketch: an unused parameter (-Wextra)."""
    work = tmp_path / "firmware"
    for sub in ("core", "antrum"):
        shutil.copytree(FIRMWARE_DIR / sub, work / sub)
    shutil.copy(SCRIPT, work / SCRIPT.name)
    with open(work / victim, "a") as f:
        f.write(
            "\nint antrum_probe(int unused_arg);\nint antrum_probe(int unused_arg) { return 0; }\n"
        )
    result = subprocess.run(
        ["bash", str(work / SCRIPT.name)], capture_output=True, text=True, timeout=120
    )
    if result.returncode == 2:
        pytest.fail(f"AVR toolchain or Arduino core missing ({INSTALL}):\n{result.stderr}")
    assert result.returncode == 1, result.stdout + result.stderr
    assert "unused_arg" in result.stderr and "-Werror=unused-parameter" in result.stderr
    assert not (work / "build" / "avr" / "antrum.hex").exists()


def test_a_missing_arduino_core_fails_with_the_install_line(tmp_path: Path) -> None:
    result = _build(tmp_path / "out", ARDUINO_DIR=str(tmp_path / "no-arduino"))
    assert result.returncode == 2
    assert INSTALL in result.stderr and "no-arduino/hardware/arduino/avr" in result.stderr
    assert not (tmp_path / "out").exists()
