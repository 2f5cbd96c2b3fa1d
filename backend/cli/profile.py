"""`antrum identify RUN_ID` and `antrum twin RUN_ID`, through the running service.

identify: the stored run (best a run of mode `identify`, e.g. `antrum simulate`-like from the
page or POST /api/runs with "mode": "identify") is identified as a rig profile in the service's
twin process; the command follows the job and prints the profile's parameters per bellow with
their source and 95 % interval. twin: the run re-simulated on a profile, and its NRMSE per
signal and bellow. Exit status 0, 1 when the job failed, 2 for a refused request or no service.
"""

from __future__ import annotations

import argparse
import sys
from typing import TextIO

from antrum.client import JobFailed
from backend.api.public import RigProfilePublic
from backend.cli.service_args import add_service_arguments, client_from

#: How each parameter is printed: unit, factor from SI.
UNITS = {
    "mass_kg": ("g", 1e3),
    "damping_n_s_per_m": ("N·s/m", 1.0),
    "stiffness_n_per_m": ("N/m", 1.0),
    "hardening_n_per_m3": ("N/m³", 1.0),
    "area_m2": ("mm²", 1e6),
    "pressure_lag_s": ("ms", 1e3),
    "regulator_gain": ("", 1.0),
    "regulator_offset_pa": ("kPa", 1e-3),
}


def add_identify_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_id", type=int, help="the stored run to identify")
    p.add_argument("--name", default="", help="the profile's name")
    p.add_argument("--notes", default="")
    add_service_arguments(p)


def add_twin_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_id", type=int, help="the stored run to simulate again")
    p.add_argument("--profile", type=int, default=None, help="the rig profile the twin plays")
    add_service_arguments(p)


def print_profile(profile: RigProfilePublic, out: TextIO) -> None:
    ident = profile.identification or {}
    out.write(f"rig profile {profile.id} ({profile.name}) from run {profile.source_run_id}")
    out.write(f" at {ident['rate_hz']:g} Hz, declared delay {1e3 * profile.delay_s:.1f} ms\n")
    for i, bellow in enumerate(ident["bellows"]):
        out.write(f"  bellow {i + 1}\n")
        for name, source in bellow["sources"].items():
            unit, scale = UNITS.get(name, ("", 1.0))
            value = bellow["params"].get(name)
            shown = "–" if value is None else f"{value * scale:.4g}"
            ci = bellow["ci95"].get(name)
            band = "" if ci is None else f" ± {ci * scale:.2g}"
            out.write(f"    {name:22s} {shown:>10}{band:<12} {unit:6s} {source}\n")
    for note in ident.get("notes", []):
        out.write(f"  note: {note}\n")


def run_identify(args: argparse.Namespace, out: TextIO = sys.stdout) -> int:
    with client_from(args) as lab:
        try:
            profile = lab.profiles.identify(
                args.run_id, args.name, args.notes, progress=sys.stderr.isatty()
            )
        except JobFailed as exc:
            out.write(f"identification failed: {exc}\n")
            return 1
    print_profile(profile, out)
    return 0


def run_twin(args: argparse.Namespace, out: TextIO = sys.stdout) -> int:
    with client_from(args) as lab:
        twin = lab.run(args.run_id).twin(args.profile)
    out.write(
        f"run {args.run_id} against its twin on {twin.attrs['plays']} "
        f"({twin.attrs['n_steps']} steps)\n"
    )
    out.write(f"  {'NRMSE %':16s}" + "".join(f"{'bellow ' + str(i + 1):>10}" for i in range(5)))
    out.write("\n")
    for name, nrmse in twin.attrs["nrmse"].items():
        cells = "".join("         –" if v is None else f"{100 * v:10.2f}" for v in nrmse)
        out.write(f"  {name:16s}{cells}\n")
        note = twin.attrs["notes"].get(name)
        if note:
            out.write(f"    ({note})\n")
    return 0
