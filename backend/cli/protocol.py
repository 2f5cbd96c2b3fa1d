"""`antrum protocol list|show|preview`: the presets and protocol files, their steps and timing,
and the reference a run of one plays (controller.motion.preview), as CSV on request."""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import TextIO

from pydantic import ValidationError

from backend.runconfig.protocol import ProtocolSteps, protocol_refusal
from controller.motion.preview import PREVIEW_RATE_HZ, preview
from controller.motion.protocol import RunProtocol
from controller.motion.protocol_presets import PRESET_NAMES, preset_protocol
from controller.motion.trajectory import N_BELLOWS


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", required=True)
    sub.add_parser("list", help="the presets, with their length and step count")
    show = sub.add_parser("show", help="a protocol's steps as JSON (SI units)")
    show.add_argument("name", help="a preset's name or a protocol file (JSON: name, steps)")
    look = sub.add_parser("preview", help="a protocol's steps and timing; --csv: its reference")
    look.add_argument("name", help="a preset's name or a protocol file (JSON: name, steps)")
    look.add_argument("--csv", type=Path, default=None, help="write the reference to this CSV")
    look.add_argument("--rate-hz", type=float, default=PREVIEW_RATE_HZ, help="points per second")
    look.add_argument("--seed", type=int, default=1, help="the run's seed (irregular steps)")


def load_protocol(name: str) -> ProtocolSteps:
    """A preset by name, or a JSON file of {name, steps, notes} (ValueError naming the field)."""
    if name in PRESET_NAMES:
        return ProtocolSteps.of(preset_protocol(name))
    path = Path(name)
    if not path.is_file():
        raise ValueError(
            f"protocol: {name!r} is neither a preset ({', '.join(PRESET_NAMES)}) nor a file"
        )
    try:
        return ProtocolSteps.model_validate(json.loads(path.read_text()))
    except json.JSONDecodeError as exc:
        raise ValueError(f"protocol: {path} is not JSON: {exc}") from None
    except ValidationError as exc:
        raise ValueError(f"protocol: {path}: {protocol_refusal(exc)}") from None


def clock(seconds: float) -> str:
    """h:mm:ss"""
    whole = round(seconds)
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


def print_steps(protocol: RunProtocol, rate_hz: float, seed: int, out: TextIO) -> None:
    view = preview(protocol, seed=seed, rate_hz=rate_hz)
    label = " (COMPRESSED for a demonstration)" if protocol.compressed else ""
    out.write(f"{protocol.name}{label}: {protocol.notes}\n")
    out.write(f"{'#':>3}  {'step':<22}{'kind':<10}{'start':>9}{'end':>9}  admittance  note\n")
    for span in view.spans:
        flags = " · waits for the operator" if span.waits else ""
        flags += " · vented" if span.vent else ""
        on = "on" if span.admittance else "off"
        out.write(
            f"{span.index + 1:>3}  {span.name:<22}{span.kind:<10}{clock(span.start_s):>9}"
            f"{clock(span.end_s):>9}  {on:<10}  {span.note}{flags}\n"
        )
    longest = protocol.longest_steps(rate_hz) / rate_hz
    out.write(f"expected {clock(protocol.expected_s)}, at most {clock(longest)}")
    out.write(" (every hold at its timeout)\n" if protocol.waits_for_operator else "\n")


def write_csv(path: Path, protocol: RunProtocol, rate_hz: float, seed: int) -> int:
    """t_s, step (index), admittance (0/1), ref_m_0..4 (m) at every point; returns the rows."""
    view = preview(protocol, seed=seed, rate_hz=rate_hz)
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["t_s", "step", "admittance", *(f"ref_m_{i}" for i in range(N_BELLOWS))])
        for t, step, on, ref in zip(view.t_s, view.step, view.admittance, view.ref_m, strict=True):
            writer.writerow([repr(float(t)), int(step), int(on), *(repr(float(x)) for x in ref)])
    return int(view.t_s.size)


def run(args: argparse.Namespace) -> int:
    out = sys.stdout
    if args.action == "list":
        out.write(f"{'preset':<16}{'steps':>6}{'expected':>10}  notes\n")
        for name in PRESET_NAMES:
            p = preset_protocol(name)
            out.write(f"{name:<16}{len(p.steps):>6}{clock(p.expected_s):>10}  {p.notes}\n")
        return 0
    steps = load_protocol(args.name)
    if args.action == "show":
        json.dump(steps.model_dump(mode="json"), out, indent=2)
        out.write("\n")
        return 0
    if not args.rate_hz > 0:
        raise ValueError(f"--rate-hz must be > 0, got {args.rate_hz}")
    protocol = steps.run_protocol()
    print_steps(protocol, args.rate_hz, args.seed, out)
    if args.csv is not None:
        rows = write_csv(args.csv, protocol, args.rate_hz, args.seed)
        out.write(f"wrote {rows} rows to {args.csv}\n")
    return 0
