"""The `antrum` command: simulate, protocol, check, replay, identify, twin, study, emulator, hil,
serve."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from antrum.client import AntrumError
from backend.cli import check as check_cli
from backend.cli import profile as profile_cli
from backend.cli import protocol as protocol_cli
from backend.cli import replay as replay_cli
from backend.cli import serve as serve_cli
from backend.cli import simulate as simulate_cli
from backend.cli import study as study_cli
from hardware.errors import RigError


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="antrum", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="closed-loop run(s) on the simulated or serial rig")
    simulate_cli.add_arguments(sim)
    protocol = sub.add_parser("protocol", help="digestion protocols: list, show, preview")
    protocol_cli.add_arguments(protocol)
    check = sub.add_parser(
        "check", help="the pre-run check of the sampled loop (stability, margins)"
    )
    check_cli.add_arguments(check)
    replay = sub.add_parser(
        "replay", help="replay a stored run on the simulated rig (through the running service)"
    )
    replay_cli.add_arguments(replay)
    identify = sub.add_parser(
        "identify", help="identify a stored run as a rig profile (through the running service)"
    )
    profile_cli.add_identify_arguments(identify)
    twin = sub.add_parser(
        "twin", help="a stored run against its simulation on a rig profile (NRMSE per bellow)"
    )
    profile_cli.add_twin_arguments(twin)
    study = sub.add_parser("study", help="a gain study: many simulated runs on Dask, the front")
    study_cli.add_arguments(study)
    # No argparse help of their own: --help goes to the binary, which lists its flags.
    sub.add_parser(
        "emulator", help="start the firmware emulator on a pty; prints its path", add_help=False
    )
    sub.add_parser(
        "hil",
        help="start the Mega 2560 build on simavr (hardware in the loop); prints its pty",
        add_help=False,
    )
    serve = sub.add_parser("serve", help="start the lab service (REST API, stream, 3D view)")
    serve_cli.add_arguments(serve)
    return parser


def main(argv: list[str] | None = None) -> int:
    args, rest = _parser().parse_known_args(argv)
    try:
        if args.command == "simulate":
            if rest:
                raise SystemExit(f"antrum simulate: unrecognised arguments: {' '.join(rest)}")
            return simulate_cli.run(args)
        if args.command == "protocol":
            if rest:
                raise SystemExit(f"antrum protocol: unrecognised arguments: {' '.join(rest)}")
            return protocol_cli.run(args)
        if args.command == "check":
            if rest:
                raise SystemExit(f"antrum check: unrecognised arguments: {' '.join(rest)}")
            return check_cli.run(args)
        if args.command == "replay":
            if rest:
                raise SystemExit(f"antrum replay: unrecognised arguments: {' '.join(rest)}")
            return replay_cli.run(args)
        if args.command in ("identify", "twin"):
            if rest:
                raise SystemExit(f"antrum {args.command}: unrecognised arguments: {' '.join(rest)}")
            run = profile_cli.run_identify if args.command == "identify" else profile_cli.run_twin
            return run(args)
        if args.command == "study":
            if rest:
                raise SystemExit(f"antrum study: unrecognised arguments: {' '.join(rest)}")
            return study_cli.run(args)
        if args.command == "emulator":
            from hardware.firmware.host.emulator import emulator_main

            return emulator_main(rest)
        if args.command == "hil":
            from hardware.firmware.host.hil import hil_main

            return hil_main(rest)
        if args.command == "serve":
            if rest:
                raise SystemExit(f"antrum serve: unrecognised arguments: {' '.join(rest)}")
            return serve_cli.serve_main(args)
    except RigError as exc:
        print(f"antrum: rig error: {exc}", file=sys.stderr)
        return 3
    except (AntrumError, ValueError) as exc:  # a refusal of the service, or no service
        print(f"antrum: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `antrum protocol show ... | head`: the reader has what it wanted
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (no flush into the closed pipe)
        return 0
    return 1


if __name__ == "__main__":
    sys.exit(main())
