"""`antrum check`: the pre-run check of the sampled loop, printed as a table or JSON.

It is the check every run passes before it starts (controller.evaluation.loop_check): the spectral
radius of the real sampled loop over the travel at the declared delay, the delay margin and the
parameter margin. Exit status 0 when the loop is stable, 1 when a run would be refused.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from typing import TextIO

import numpy as np

from controller.evaluation.loop_check import (
    MAX_DELAY_MARGIN_S,
    PARAMETER_TARGET,
    LoopReport,
    check_loop,
)
from controller.laws.design import DEFAULT_RATE_HZ, LAWS, ControllerConfig
from controller.laws.horizon import HORIZONS
from controller.model.params import BellowParams, default_weights
from controller.motion.trajectory import MAX_STROKE_M


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rate-hz", type=float, default=DEFAULT_RATE_HZ)
    p.add_argument("--law", choices=LAWS, default="offset-free")
    p.add_argument(
        "--delay-steps",
        type=float,
        default=0.0,
        help="declared sensing-to-actuation delay, in control periods (may be fractional)",
    )
    p.add_argument("--delay-ms", type=float, default=None, help="the same in ms (overrides)")
    p.add_argument("--horizon", choices=HORIZONS, default=None, help="default: receding")
    p.add_argument(
        "--position-weight-scale",
        type=float,
        default=1.0,
        help="multiply the position weight Q[0,0] (and F_T) of the law's default weights",
    )
    p.add_argument(
        "--no-pressure-sensor",
        action="store_true",
        help="the rig measures no chamber pressure (as the Mega sketch's board)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")


def build_config(args: argparse.Namespace) -> ControllerConfig:
    weights = default_weights(args.law)
    if args.position_weight_scale != 1.0:
        weights = weights.scaled(args.position_weight_scale)
    if args.horizon is not None:
        weights = replace(weights, horizon=args.horizon)
    delay_s = args.delay_ms * 1e-3 if args.delay_ms is not None else args.delay_steps / args.rate_hz
    return ControllerConfig(
        rate_hz=args.rate_hz,
        bellow=BellowParams(travel_max_m=MAX_STROKE_M),
        weights=weights,
        law=args.law,
        delay_s=delay_s,
        use_measured_pressure=not args.no_pressure_sensor,
    )


def _fmt(x: float | None, unit: str = "", digits: int = 3) -> str:
    if x is None:
        return "n/a (unstable)"
    if math.isinf(x):
        return f"beyond {MAX_DELAY_MARGIN_S * 1e3:.0f} ms (the search's bound)"
    return f"{x:.{digits}g}{unit}"


def print_report(report: LoopReport, out: TextIO) -> None:
    verdict = "stable" if report.stable else "UNSTABLE: a run would be refused"
    out.write(
        f"{report.law} law, {report.rate_hz:g} Hz, {report.horizon} horizon, declared delay "
        f"{report.delay_s * 1e3:.1f} ms\n"
    )
    out.write(
        f"  spectral radius per step  {report.spectral_radius:.4f} (worst at x = "
        f"{report.worst_disp_m * 1e3:.1f} mm): {verdict}\n"
    )
    margin_s, periods = report.delay_margin_s, report.delay_margin_periods
    if margin_s is None or periods is None or math.isinf(margin_s):
        out.write(f"  delay margin              {_fmt(margin_s)}\n")
    else:
        out.write(
            f"  delay margin              {margin_s * 1e3:.0f} ms ({periods:.2f} periods) of "
            "extra, unmodelled delay\n"
        )
    pm = report.parameter_margin
    out.write(
        "  parameter margin          "
        + ("n/a (unstable)" if pm is None else f"±{pm * 100:.0f} % on k, c, A_b and τ_p")
        + "\n"
    )
    corner = report.worst_corner_radius
    if corner is not None:
        ok = "stable" if corner < 1 else "UNSTABLE"
        out.write(
            f"  ±{PARAMETER_TARGET * 100:.0f} % corners{'':14}worst radius {corner:.4f}: {ok}\n"
        )


def run(args: argparse.Namespace) -> int:
    report = check_loop(build_config(args))
    if args.json:
        data = {
            k: (None if isinstance(v, float) and not np.isfinite(v) else v)
            for k, v in report.to_dict().items()
        }
        if report.delay_margin_s is not None and math.isinf(report.delay_margin_s):
            data["delay_margin_s"] = data["delay_margin_periods"] = None
            data["delay_margin_beyond_s"] = MAX_DELAY_MARGIN_S
        json.dump(data, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print_report(report, sys.stdout)
    return 0 if report.stable else 1
