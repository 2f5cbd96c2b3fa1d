# Antrum: the two commands a lab needs are `make run` and `make test`.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
# bash: `make test` reads each pytest's exit status through its tee (PIPESTATUS)
SHELL := /bin/bash
STAMP := $(VENV)/.installed

.PHONY: run compare test bench lint install lock emulator firmware-avr hil clean system-tools

$(BIN)/python:
	@command -v $(PY) >/dev/null 2>&1 || { echo "need $(PY) on PATH"; exit 1; }
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

# Every install takes the locked versions (requirements-dev.lock; the image takes
# requirements.lock, the same versions without the dev tools), then the project itself with no
# dependency of its own choosing. `make lock` refreshes both from pyproject.toml.
$(STAMP): pyproject.toml requirements-dev.lock | $(BIN)/python
	$(BIN)/pip install -q -r requirements-dev.lock
	$(BIN)/pip install -q --no-deps -e .
	@touch $(STAMP)

install: $(STAMP)

# Both locks from pyproject.toml, resolved by uv for Python 3.11: today's pins kept and what
# pyproject gained added; UPGRADE=1 takes the newest versions it admits. Review the diff, run
# `make test`, commit both files.
lock: | $(BIN)/python
	$(BIN)/pip install -q uv
	$(BIN)/uv pip compile pyproject.toml --extra dev --python-version 3.11 --no-header \
		$(if $(UPGRADE),--upgrade) -o requirements-dev.lock
	$(BIN)/uv pip compile pyproject.toml --python-version 3.11 --no-header \
		-c requirements-dev.lock -o requirements.lock

# The dashboard on the simulated rig with SQLite (data/antrum.db): http://127.0.0.1:8000
# PORT=... and VISER_PORT=... choose the HTTP and 3D view ports (VISER_PORT=0: no 3D view).
run: $(STAMP)
	$(BIN)/antrum serve $(if $(PORT),--port $(PORT)) $(if $(VISER_PORT),--viser-port $(VISER_PORT))

# The paper's comparison on the simulated rig, printed as a table.
compare: $(STAMP)
	$(BIN)/antrum simulate --object gelatin-round --mode custom --admittance compare --duration-s 60 --rate-hz 18

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy controller hardware loop backend antrum

# The browser tests need Debian's Chromium, the deployment test docker-compose (no engine), the
# firmware test the AVR toolchain and Arduino core, the hardware-in-the-loop tests simavr (its
# library and headers; the simavr command runs an .elf by hand): installed with apt when we
# are root, otherwise a message that says how. Each entry is file:package.
SIMAVR_PARTS := $(firstword $(wildcard /usr/lib/*/libsimavrparts.so.1) /usr/lib/x86_64-linux-gnu/libsimavrparts.so.1)
SYSTEM_TOOLS := /usr/bin/chromium:chromium /usr/bin/docker-compose:docker-compose \
	/usr/bin/avr-g++:gcc-avr /usr/lib/avr/include/avr/io.h:avr-libc \
	/usr/share/arduino/hardware/arduino/avr/cores/arduino/Arduino.h:arduino-core-avr \
	/usr/bin/simavr:simavr /usr/include/simavr/sim_avr.h:libsimavr-dev $(SIMAVR_PARTS):libsimavrparts1
system-tools:
	@missing=""; for pair in $(SYSTEM_TOOLS); do \
		test -e "$${pair%%:*}" || missing="$$missing $${pair##*:}"; done; \
	if [ -n "$$missing" ]; then \
		if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
			echo "installing$$missing with apt-get"; \
			apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
		else \
			echo "the tests need$$missing: sudo apt-get update && sudo apt-get install -y$$missing"; \
			exit 1; \
		fi; \
	fi

# The suite in three parts, each with its 25 slowest tests listed. First what may share the
# cores, on PYTEST_WORKERS xdist workers (most of it waits on servers and subprocesses), each
# test file on one worker so a module's server starts once; then the browser tests (marked
# `browser`: their waits are bounded in wall time, which the CPU-bound first part starved),
# two at a time beside each other only; then the tests marked `alone` (bounds on wall time:
# pacing, e-stop latency, stall detection, the real-time emulator and HIL harness, the 3D view's
# frames), one at a time with nothing beside them. Every part runs whatever the others say; the
# target fails if any did, and ends with what failed in each (test-output/*.log). The emulator
# and the HIL harness are built before, once, not by several workers at a time.
PYTEST_WORKERS ?= 3
BROWSER_WORKERS ?= 2
test: $(STAMP) lint system-tools emulator hil
	@mkdir -p test-output; status=0; \
	$(BIN)/pytest -q -rfE --durations=25 -n $(PYTEST_WORKERS) --dist loadfile \
		-m "not alone and not browser" 2>&1 | tee test-output/parallel.log; \
	test $${PIPESTATUS[0]} = 0 || status=1; \
	$(BIN)/pytest -q -rfE --durations=25 -n $(BROWSER_WORKERS) --dist loadfile -m browser \
		2>&1 | tee test-output/browser.log; test $${PIPESTATUS[0]} = 0 || status=1; \
	$(BIN)/pytest -q -rfE --durations=25 -m alone 2>&1 | tee test-output/alone.log; \
	test $${PIPESTATUS[0]} = 0 || status=1; \
	echo "== what failed, each part (test-output/parallel.log, browser.log, alone.log) =="; \
	grep -hE '^(FAILED|ERROR) |^[0-9]+ (passed|failed)' test-output/parallel.log \
		test-output/browser.log test-output/alone.log; \
	exit $$status

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) build *.egg-info

# The sketch for the Arduino Mega 2560 with Debian's gcc-avr and Arduino core (build/avr/*.hex).
firmware-avr:
	bash hardware/firmware/build_avr.sh

# The firmware's portable core built on the host into a pty emulator (no Arduino toolchain), on
# the host programs' shared main, pty and options (hostrun/, which the HIL harness uses too):
# hardware/firmware/host/emulator.py is the one definition of its sources and flags, and builds
# it only when a source is newer (build/antrum-emulator).
emulator: $(STAMP)
	$(BIN)/python -c "from hardware.firmware.host.emulator import build_emulator; print(build_emulator())"

# The Mega 2560 build run on simavr with the board's sensors, valves and the bellow plant (the
# hardware-in-the-loop harness, hardware/firmware/hil): builds it and the .elf it loads.
hil: $(STAMP) system-tools
	$(BIN)/python -m hardware.firmware.host.hil --build
