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
import time
from typing import Any, TextIO

from backend.cli.service_client import ServiceClient, add_service_arguments, client_from

POLL_S = 0.1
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


def follow(client: ServiceClient, job: dict[str, Any], out: TextIO) -> dict[str, Any]:
    while job["state"] not in ("done", "failed"):
        if out.isatty():
            out.write(f"\r  {100 * job['progress']:5.1f} %  {job['message']:<40}")
            out.flush()
        time.sleep(POLL_S)
        job = client.call("GET", f"/api/jobs/{job['id']}")
    if out.isatty():
        out.write("\n")
    return job


def print_profile(profile: dict[str, Any], out: TextIO) -> None:
    ident = profile["identification"]
    out.write(
        f"rig profile {profile['id']} ({profile['name']}) from run {profile['source_run_id']}"
    )
    out.write(f" at {ident['rate_hz']:g} Hz, declared delay {1e3 * profile['delay_s']:.1f} ms\n")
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
    client = client_from(args)
    body = {"run_id": args.run_id, "name": args.name, "notes": args.notes}
    job = follow(client, client.call("POST", "/api/profiles", body), out)
    if job["state"] != "done":
        out.write(f"identification failed: {job['error']}\n")
        return 1
    print_profile(client.call("GET", f"/api/profiles/{job['result']['profile_id']}"), out)
    return 0


def run_twin(args: argparse.Namespace, out: TextIO = sys.stdout) -> int:
    client = client_from(args)
    query = "" if args.profile is None else f"?profile={args.profile}"
    twin = client.call("GET", f"/api/runs/{args.run_id}/twin{query}", timeout_s=600)
    out.write(f"run {args.run_id} against its twin on {twin['plays']} ({twin['n_steps']} steps)\n")
    out.write(f"  {'NRMSE %':16s}" + "".join(f"{'bellow ' + str(i + 1):>10}" for i in range(5)))
    out.write("\n")
    for name, signal in twin["signals"].items():
        cells = "".join("         –" if v is None else f"{100 * v:10.2f}" for v in signal["nrmse"])
        out.write(f"  {name:16s}{cells}\n")
        if signal["note"]:
            out.write(f"    ({signal['note']})\n")
    return 0
