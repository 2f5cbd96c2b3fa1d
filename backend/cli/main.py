"""The `antrum` command: simulate, protocol, check, replay, identify, twin, study, emulator, hil,
serve.

Each subcommand's module is imported only when that subcommand runs (its arguments are added
then too): `antrum serve` need not load the client, the study planner and scipy.signal, which
took 2.7 s of CPU at every start, nor `antrum simulate` the server."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
from typing import NamedTuple

from hardware.errors import RigError


class Subcommand(NamedTuple):
    """A subcommand: its help, then its module under backend/cli/ and that module's functions
    that add its arguments and run it (None: it passes what it did not parse to a binary)."""

    help: str
    module: str
    add_arguments: str | None
    run: str


COMMANDS = {
    "simulate": Subcommand(
        "closed-loop run(s) on the simulated or serial rig", "simulate", "add_arguments", "run"
    ),
    "protocol": Subcommand(
        "digestion protocols: list, show, preview", "protocol", "add_arguments", "run"
    ),
    "check": Subcommand(
        "the pre-run check of the sampled loop (stability, margins)",
        "check", "add_arguments", "run",
    ),
    "replay": Subcommand(
        "replay a stored run on the simulated rig (through the running service)",
        "replay", "add_arguments", "run",
    ),
    "identify": Subcommand(
        "identify a stored run as a rig profile (through the running service)",
        "profile", "add_identify_arguments", "run_identify",
    ),
    "twin": Subcommand(
        "a stored run against its simulation on a rig profile (NRMSE per bellow)",
        "profile", "add_twin_arguments", "run_twin",
    ),
    "study": Subcommand(
        "a gain study: many simulated runs on Dask, the front", "study", "add_arguments", "run"
    ),
    # No argparse help of their own: --help goes to the binary, which lists its flags.
    "emulator": Subcommand(
        "start the firmware emulator on a pty; prints its path",
        "hardware.firmware.host.emulator", None, "emulator_main",
    ),
    "hil": Subcommand(
        "start the Mega 2560 build on simavr (hardware in the loop); prints its pty",
        "hardware.firmware.host.hil", None, "hil_main",
    ),
    "serve": Subcommand(
        "start the lab service (REST API, stream, 3D view)", "serve", "add_arguments", "serve_main"
    ),
}  # fmt: skip


def _module(command: Subcommand) -> object:
    name = command.module if "." in command.module else f"backend.cli.{command.module}"
    return importlib.import_module(name)


def _parser(chosen: str | None) -> argparse.ArgumentParser:
    """Every subcommand with its help; the arguments of `chosen` only (its module imported)."""
    parser = argparse.ArgumentParser(prog="antrum", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, command in COMMANDS.items():
        p = sub.add_parser(name, help=command.help, add_help=command.add_arguments is not None)
        if name == chosen and command.add_arguments is not None:
            getattr(_module(command), command.add_arguments)(p)
    return parser


def _refused(exc: BaseException) -> bool:
    """A refusal of the service, or no service: antrum.client's errors (only raised once the
    client was imported) and a ValueError of our own checks."""
    errors = sys.modules.get("antrum.client.errors")
    return isinstance(exc, ValueError) or (
        errors is not None and isinstance(exc, errors.AntrumError)
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    chosen = next((a for a in argv if not a.startswith("-")), None)
    args, rest = _parser(chosen).parse_known_args(argv)
    command = COMMANDS[args.command]
    try:
        if command.add_arguments is None:  # a binary's launcher takes the rest itself
            return int(getattr(_module(command), command.run)(rest))
        if rest:
            raise SystemExit(f"antrum {args.command}: unrecognised arguments: {' '.join(rest)}")
        return int(getattr(_module(command), command.run)(args))
    except RigError as exc:
        print(f"antrum: rig error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `antrum protocol show ... | head`: the reader has what it wanted
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (no flush into the closed pipe)
        return 0
    except Exception as exc:
        if not _refused(exc):
            raise
        print(f"antrum: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
