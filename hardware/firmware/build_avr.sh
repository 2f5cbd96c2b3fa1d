#!/usr/bin/env bash
# Builds the Antrum sketch for the Arduino Mega 2560 with Debian's AVR toolchain, the way the
# Arduino IDE does: the AVR core and Wire into core.a (only what the sketch uses gets linked),
# the firmware core and the sketch as objects, then antrum.elf, antrum.hex and the sizes.
#
#   bash hardware/firmware/build_avr.sh [OUT_DIR]      (default hardware/firmware/build/avr)
#
# Needs: apt-get install -y gcc-avr avr-libc arduino-core-avr
# ARDUINO_DIR overrides where the AVR core lives (default /usr/share/arduino). OUT_DIR is wiped.
# Our files (core/, antrum/) build with -Wall -Wextra -Werror; the Arduino sources with the
# IDE's default (none). Their headers are on -I, not -isystem: avr-gcc wraps -isystem headers in
# an implicit extern "C", which breaks Arduino.h's C++ overloads.
# ANTRUM_DEFINES adds -D flags to our files only, for a debug build in another OUT_DIR (the HIL
# harness's timing marks: ANTRUM_DEFINES=-DANTRUM_HIL_PROBES); make firmware-avr sets none.
# Exit status: 0 built, 1 compile/link error, 2 toolchain or Arduino core missing.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
OUT="${1:-$HERE/build/avr}"
ARDUINO_DIR="${ARDUINO_DIR:-/usr/share/arduino}"
AVR="$ARDUINO_DIR/hardware/arduino/avr"
CORE="$AVR/cores/arduino"
VARIANT="$AVR/variants/mega"
WIRE="$AVR/libraries/Wire/src"
INSTALL_HINT="install them with: apt-get install -y gcc-avr avr-libc arduino-core-avr"

missing=""
for tool in avr-gcc avr-g++ avr-ar avr-objcopy avr-size; do
    command -v "$tool" >/dev/null 2>&1 || missing="$missing $tool"
done
if command -v avr-gcc >/dev/null 2>&1 &&
    ! echo '#include <avr/io.h>' | avr-gcc -mmcu=atmega2560 -E -x c - >/dev/null 2>&1; then
    missing="$missing avr-libc"
fi
for dir in "$CORE" "$VARIANT" "$WIRE/utility"; do
    [ -d "$dir" ] || missing="$missing $dir"
done
if [ -n "$missing" ]; then
    echo "build_avr: missing:$missing; $INSTALL_HINT (or set ARDUINO_DIR)" >&2
    exit 2
fi

MCU=(-mmcu=atmega2560 -DF_CPU=16000000L -DARDUINO=10807 -DARDUINO_AVR_MEGA2560 -DARDUINO_ARCH_AVR)
COMMON=(-c -g -Os -ffunction-sections -fdata-sections "${MCU[@]}")
CFLAGS=("${COMMON[@]}" -std=gnu11)
# -fno-exceptions / -fno-threadsafe-statics: the IDE's C++ flags for AVR (no unwinder, no guards).
CXXFLAGS=("${COMMON[@]}" -std=gnu++11 -fno-exceptions -fno-threadsafe-statics)
ARDUINO_INC=(-I "$CORE" -I "$VARIANT" -I "$WIRE" -I "$WIRE/utility")
OURS_WARN=(-Wall -Wextra -Werror)
read -r -a OURS_DEFINES <<<"${ANTRUM_DEFINES:-}"

rm -rf "$OUT"
mkdir -p "$OUT/arduino" "$OUT/antrum"

# One compile job per source, two at a time (the machines have two cores); any failure fails all.
JOBS=()
compile() {  # compile OUTPUT.o COMPILER FLAGS... SOURCE
    local obj="$1"
    shift
    "$@" -o "$obj" &
    JOBS+=("$!")
    if [ "${#JOBS[@]}" -ge "${AVR_JOBS:-2}" ]; then wait_jobs; fi
}
wait_jobs() {
    local failed=0
    for pid in "${JOBS[@]}"; do wait "$pid" || failed=1; done
    JOBS=()
    [ "$failed" = 0 ] || { echo "build_avr: compile failed" >&2; exit 1; }
}

# The Arduino core and Wire at the IDE's default warning level, none (-w): gcc-avr 5.4 warns on
# twi.c's fallthrough attributes. Its float.h defines DECIMAL_DIG for C99 only, not for C++11,
# and the 1.8.7 core's WString.cpp needs it (the IDE ships gcc 7, which defines it): the value
# for the core alone, so our own files see the unchanged float.h.
ARDUINO_C=(-w)
ARDUINO_CXX=(-w -DDECIMAL_DIG=__DECIMAL_DIG__)
shopt -s nullglob
for src in "$CORE"/*.c "$CORE"/*.cpp "$CORE"/*.S "$WIRE"/*.cpp "$WIRE"/utility/*.c; do
    obj="$OUT/arduino/$(basename "$src").o"
    case "$src" in
        *.c) compile "$obj" avr-gcc "${CFLAGS[@]}" "${ARDUINO_C[@]}" "${ARDUINO_INC[@]}" "$src" ;;
        *.cpp) compile "$obj" avr-g++ "${CXXFLAGS[@]}" "${ARDUINO_CXX[@]}" "${ARDUINO_INC[@]}" "$src" ;;
        *.S) compile "$obj" avr-gcc "${COMMON[@]}" "${ARDUINO_C[@]}" -x assembler-with-cpp \
            "${ARDUINO_INC[@]}" "$src" ;;
    esac
done
wait_jobs
avr-ar rcs "$OUT/core.a" "$OUT"/arduino/*.o

# The sketch as the IDE sees it: Arduino.h first, then the .ino, errors still naming the .ino.
SKETCH="$HERE/antrum/antrum.ino"
{
    echo '#include <Arduino.h>'
    echo "#line 1 \"$SKETCH\""
    cat "$SKETCH"
} >"$OUT/antrum/antrum.ino.cpp"

OURS_INC=(-I "$HERE/antrum" -I "$HERE/core" "${ARDUINO_INC[@]}")
for src in "$HERE"/core/*.cpp "$OUT/antrum/antrum.ino.cpp"; do
    compile "$OUT/antrum/$(basename "$src").o" \
        avr-g++ "${CXXFLAGS[@]}" "${OURS_WARN[@]}" "${OURS_DEFINES[@]}" "${OURS_INC[@]}" "$src"
done
wait_jobs

# Our objects first so the archive resolves what they reference; -lm after, as the IDE links.
avr-gcc -Os -g -Wl,--gc-sections -mmcu=atmega2560 -o "$OUT/antrum.elf" \
    "$OUT"/antrum/*.o "$OUT/core.a" -L"$OUT" -lm
avr-objcopy -O ihex -R .eeprom "$OUT/antrum.elf" "$OUT/antrum.hex"

# Flash = .text + .data (the initialisers live in flash); static RAM = .data + .bss + .noinit.
avr-size -A "$OUT/antrum.elf" | awk -v out="$OUT" '
    $1 == ".text" || $1 == ".data" { flash += $2 }
    $1 == ".data" || $1 == ".bss" || $1 == ".noinit" { ram += $2 }
    END {
        printf "antrum.elf: flash %d of 253952 bytes (%.1f%%), static RAM %d of 8192 bytes (%.1f%%)\n",
            flash, 100 * flash / 253952, ram, 100 * ram / 8192
        printf "hex: %s/antrum.hex\n", out
    }'
