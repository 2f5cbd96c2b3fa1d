"""What the emulator's and the harness's launchers share (emulator.py, hil.py).

`build_host_program()` compiles a host program with g++, on the C++ both share
(hardware/firmware/hostrun/: main loop, pty, options), when the binary is missing or older than
a source; `HostProcess` runs one, reads the pty path from its first stdout line and collects its
stderr events; `command_main` is the `antrum emulator` / `antrum hil` command around them.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import select
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Self

FIRMWARE_DIR = Path(__file__).resolve().parents[1]
HOSTRUN_DIR = FIRMWARE_DIR / "hostrun"


class LaunchError(RuntimeError):
    """A host program could not be built or started; the message carries the compiler's or
    its own words."""


def hostrun_sources() -> list[Path]:
    """The C++ every host program is built with (hostrun/*.cpp and *.h)."""
    return sorted([*HOSTRUN_DIR.glob("*.cpp"), *HOSTRUN_DIR.glob("*.h")])


def build_dir() -> Path:
    """hardware/firmware/build, or a temp dir where the package is installed read-only."""
    preferred = FIRMWARE_DIR / "build"
    try:
        preferred.mkdir(parents=True, exist_ok=True)
        if os.access(preferred, os.W_OK):
            return preferred
    except OSError:
        pass
    fallback = Path(tempfile.gettempdir()) / "antrum-emulator-build"
    fallback.mkdir(parents=True, exist_ok=True)
    return fallback


def is_fresh(target: Path, sources: list[Path]) -> bool:
    """Whether `target` exists and is at least as new as every source."""
    if not target.exists():
        return False
    built = target.stat().st_mtime
    return all(src.stat().st_mtime <= built for src in sources)


def build_host_program(
    name: str,
    sources: list[Path],
    flags: list[str],
    *,
    force: bool = False,
    what: str = "emulator",
    error: type[LaunchError] = LaunchError,
) -> Path:
    """build_dir()/name from the .cpp among `sources` and hostrun/'s with g++ and `flags`
    (include paths, libraries; hostrun's headers are "hostrun/NAME.h"), unless it is already
    newer than every source. One build at a time across processes (a lock file): parallel
    test sessions compile once. Failures raise `error`."""
    sources = sorted({*sources, *hostrun_sources()})
    out_dir = build_dir()
    binary = out_dir / name
    if not force and is_fresh(binary, sources):
        return binary
    compiler = shutil.which("g++")
    if compiler is None:
        raise error("g++ not found: install a C++17 compiler (Debian: build-essential)")
    with open(out_dir / ".build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not force and is_fresh(binary, sources):
            return binary
        tmp = out_dir / f".{name}.{os.getpid()}"
        cpp = [str(p) for p in sources if p.suffix == ".cpp"]
        cmd = [compiler, "-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{FIRMWARE_DIR}",
               *cpp, "-o", str(tmp), *flags]  # fmt: skip
        result = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            raise error(f"building the {what} failed:\n{result.stderr[-4000:]}")
        os.replace(tmp, binary)
    return binary


class HostProcess:
    """A running host program. `start(*flags)` returns self; `port` is its pty path.

    Its stderr event lines ("event NAME bellow=B value=V t_s=T") are collected in `events`
    (and echoed to `echo` if given). Subclasses say how to build it (`_build`) and may add to
    its command line (`_command`).
    """

    what = "host program"
    error: type[LaunchError] = LaunchError

    def __init__(self, binary: Path | None = None, *, echo: IO[str] | None = None) -> None:
        self._binary = binary
        self._echo = echo
        self._proc: subprocess.Popen[str] | None = None
        self._port: str | None = None
        self._lines: list[str] = []
        self._cond = threading.Condition()
        self._reader: threading.Thread | None = None

    def _build(self) -> Path:
        raise NotImplementedError

    def _command(self, flags: tuple[str, ...]) -> list[str]:
        return [str(self._binary or self._build()), *flags]

    def start(self, *flags: str, timeout_s: float = 10.0) -> Self:
        if self._proc is not None:
            raise self.error(f"this {type(self).__name__} was already started")
        self._proc = proc = subprocess.Popen(
            self._command(flags),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stdout is not None and proc.stderr is not None
        self._reader = threading.Thread(target=self._collect, args=(proc.stderr,), daemon=True)
        self._reader.start()
        ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
        line = proc.stdout.readline().strip() if ready else ""
        if not line.startswith("/"):
            self.kill()
            if self._reader is not None:
                self._reader.join(2.0)
            with self._cond:
                said = "".join(self._lines[-20:])
            raise self.error(
                f"{self.what} {flags} gave no pty path (got {line!r}); it said:\n{said}"
            )
        self._port = line
        return self

    def _collect(self, stream: IO[str]) -> None:
        for line in stream:
            with self._cond:
                self._lines.append(line)
                self._cond.notify_all()
            if self._echo is not None:
                self._echo.write(line)
                self._echo.flush()

    @property
    def port(self) -> str:
        if self._port is None:
            raise self.error(f"{self.what} not started")
        return self._port

    @property
    def events(self) -> list[str]:
        """Names of the events so far, in order (e.g. "vent_host", "fault", "vent_watchdog")."""
        with self._cond:
            return [ln.split()[1] for ln in self._lines if ln.startswith("event ")]

    def event_lines(self) -> list[str]:
        with self._cond:
            return [ln.rstrip("\n") for ln in self._lines if ln.startswith("event ")]

    def event_fields(self, name: str) -> list[dict[str, str]]:
        """Every `name` event so far as its key=value fields (bellow, value, t_s, ...)."""
        out = []
        for line in self.event_lines():
            parts = line.split()
            if parts[1] == name:
                out.append(dict(p.split("=", 1) for p in parts[2:] if "=" in p))
        return out

    def wait_for_event(self, name: str, timeout_s: float = 2.0, *, count: int = 1) -> bool:
        """Whether event `name` has occurred `count` times (in all) within timeout_s."""
        end = time.monotonic() + timeout_s
        with self._cond:
            while self.events.count(name) < count:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    @property
    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    @property
    def returncode(self) -> int | None:
        return None if self._proc is None else self._proc.poll()

    def kill(self) -> None:
        """SIGKILL: the board dies mid-run, nothing is closed cleanly."""
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()

    def stop(self, timeout_s: float = 3.0) -> int | None:
        """SIGTERM and wait (SIGKILL if it will not go); returns the exit code. The lines it
        wrote on its way out (final figures) are in `event_lines()` afterwards."""
        proc = self._proc
        if proc is None:
            return None
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.kill()
        if self._reader is not None:
            self._reader.join(timeout_s)
        if proc.stdout is not None:
            proc.stdout.close()
        return proc.returncode

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


class StablePort:
    """A path that names whichever pty a host program has now, as udev's /dev/serial/by-id/…
    names a board across a replug: a rig given `path` reopens it on a reconnect and finds the
    program started since. `point_at` re-points it atomically (a new symlink renamed over the
    old), so an open never sees it missing."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def point_at(self, pty: str) -> None:
        staged = self.path.with_name(f".{self.path.name}.{os.getpid()}")
        with contextlib.suppress(FileNotFoundError):
            staged.unlink()
        os.symlink(pty, staged)
        os.replace(staged, self.path)


def command_main(
    command: str,
    args: list[str],
    build: Callable[[], Path],
    launch: Callable[[Path, list[str]], tuple[HostProcess, list[str]]],
    *,
    foreground: tuple[str, ...] = ("--help", "-h"),
    help_note: str | None = None,
) -> int:
    """`antrum COMMAND [flags]`: build the binary if needed; with a flag of `foreground`
    (--help, a self-test) run it on the flags and return its status (after `help_note` for
    --help); else start `launch(binary, args)` (the process and the flags it is started with),
    print its pty path first and run until Ctrl-C (serve_until_interrupted). A build that
    fails returns 1."""
    try:
        binary = build()
        if any(a in foreground for a in args):
            if help_note is not None and ("--help" in args or "-h" in args):
                print(help_note, file=sys.stderr)
            return subprocess.run([str(binary), *args], check=False).returncode
        proc, flags = launch(binary, args)
    except LaunchError as exc:
        print(exc, file=sys.stderr)
        return 1
    return serve_until_interrupted(proc, flags, command)


def serve_until_interrupted(proc: HostProcess, args: list[str], command: str) -> int:
    """Starts `proc`, prints its pty path as the first stdout line, runs until Ctrl-C or until
    it exits; returns 0 on Ctrl-C, else its exit status (2 if it would not start)."""
    try:
        proc.start(*args)
    except LaunchError as exc:
        print(exc, file=sys.stderr)
        return 2
    print(proc.port, flush=True)
    print(f"antrum {command} on {proc.port}; Ctrl-C stops it", file=sys.stderr, flush=True)
    interrupted = False
    code: int | None = None
    try:
        while proc.alive:
            time.sleep(0.2)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        with contextlib.suppress(KeyboardInterrupt):
            code = proc.stop()
    return 0 if interrupted else (code or 0)
