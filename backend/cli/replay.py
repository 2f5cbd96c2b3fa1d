"""`antrum replay RUN_ID`: replay a stored run through the lab service, then say how its samples
compare with the source's.

The service owns the worker and the database (one writer), so the command asks it: POST
/api/runs/{id}/replay, waits for the new run to end, then GET /api/runs/{new}/difference. The
service's address and token come from the same settings `antrum serve` reads (ANTRUM_HOST,
ANTRUM_HTTP_PORT, ANTRUM_API_TOKEN) unless --url / --token say otherwise.

A replay ends as its source did: a stopped or e-stopped run's replay is stopped or aborted at
the same step, and the command says so. Exit status: 0 when the replay ended as its source
did (with --check: and is bit-identical to it), 1 when it did not (or differs, with --check),
2 for a refused request or no service.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, TextIO

from backend.api.public import RunPublic
from backend.cli.service_args import add_service_arguments, client_from


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_id", type=int, help="the stored run to replay")
    add_service_arguments(p)
    p.add_argument("--name", default="", help="the new run's name (default: 'replay of run N')")
    p.add_argument("--operator", default="")
    p.add_argument("--realtime", action="store_true", help="pace it at its rate (to watch it)")
    p.add_argument("--check", action="store_true", help="exit 1 unless bit-identical")
    p.add_argument("--json", action="store_true", help="print the difference as JSON")


def ending_line(ended: RunPublic, source: RunPublic) -> str:
    """How the replay ended, and whether that is how its source ended."""
    said = f"{ended.status} after {ended.n_samples} steps"
    if ended.status == source.status:
        said += f", as run {source.id} did"
    else:
        said += f", but run {source.id} ended {source.status}"
    return f"  {said}" + (f": {ended.reason}" if ended.reason else "") + "\n"


def report(diff: dict[str, Any], out: TextIO) -> None:
    worst = diff["max_abs_difference"]
    if diff["identical"]:
        out.write(f"  identical to run {diff['other_id']}: {diff['steps_compared']} steps, ")
        out.write("every signal bit for bit\n")
        return
    out.write(f"  differs from run {diff['other_id']} from step {diff['first_different_step']}")
    out.write(f" ({diff['steps_compared']} steps compared")
    if diff["steps_only_in_run"] or diff["steps_only_in_other"]:
        out.write(
            f", {diff['steps_only_in_run']} only in the replay,"
            f" {diff['steps_only_in_other']} only in the source"
        )
    out.write(")\n  largest |difference| (SI units):\n")
    for name, value in worst.items():
        out.write(f"    {name:18s} {value:.3g}\n")


def run(args: argparse.Namespace, out: TextIO = sys.stdout) -> int:
    with client_from(args) as lab:
        source = lab.run(args.run_id)
        replay = source.replay(name=args.name, operator=args.operator, realtime=args.realtime)
        out.write(f"run {replay.id} replays run {args.run_id} on the simulated rig\n")
        ended = replay.wait(progress=sys.stderr.isatty())
        out.write(ending_line(ended, source.refresh()))
        diff = replay.difference()
    if args.json:
        out.write(json.dumps(diff, indent=2) + "\n")
    else:
        report(diff, out)
    if ended.status != source.info.status:
        return 1
    return 1 if args.check and not diff["identical"] else 0
