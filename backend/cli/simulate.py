"""`antrum simulate`: a closed-loop run (or the paper's comparison) printed as a table or JSON."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any, TextIO

from pydantic import ValidationError

from backend.cli import simulate_protocol as protocol_run
from backend.cli.protocol import load_protocol
from backend.runconfig.build import loop_settings, simulated_rig
from backend.runconfig.model import RunConfig
from backend.runconfig.request import RunCreate
from backend.runconfig.resolve import NoLookups, ServiceDefaults, readable, resolve
from backend.storage.exports import write_recordings_csv
from controller.evaluation.metrics import METRIC_NAMES
from controller.evaluation.paper import PAPER_RESULTS
from controller.laws.design import LAWS
from hardware.rig import Rig
from hardware.simulated.actuator import VALVE_MODELS, ValveOptions
from hardware.simulated.objects import OBJECT_NAMES
from hardware.simulated.rig import SimulationOptions
from loop.experiment import RunResult, change_pct, run_experiment

#: How each metric is shown in the table: label, SI-to-display factor, unit.
DISPLAY = {
    "mean_force_n": ("mean force", 1.0, "N"),
    "rms_force_n": ("RMS force", 1.0, "N"),
    "peak_force_n": ("peak force", 1.0, "N"),
    "time_above_s": ("time above threshold", 1.0, "s"),
    "cycle_freq_hz": ("force cycle frequency", 1.0, "Hz"),
    "tracking_rms_m": ("tracking RMS vs x_d", 1e3, "mm"),
    "tracking_max_m": ("tracking max vs x_d", 1e3, "mm"),
    "tracking_rms_xr_m": ("tracking RMS vs x_r", 1e3, "mm"),
    "tracking_max_xr_m": ("tracking max vs x_r", 1e3, "mm"),
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--object", choices=OBJECT_NAMES, default="gelatin-round")
    p.add_argument(
        "--mode", choices=("fasting", "postprandial", "custom"), default=None, help="default custom"
    )
    p.add_argument(
        "--admittance",
        choices=("on", "off", "compare"),
        default=None,
        help="default compare; a --protocol run takes its steps' (one run)",
    )
    p.add_argument(
        "--protocol",
        default=None,
        metavar="NAME|FILE",
        help="play a protocol (a preset or a JSON file, see `antrum protocol`): its steps set "
        "the motion, the admittance and the duration; a hold that waits for an operator is "
        "continued after its expected_s (no one is there)",
    )
    p.add_argument("--duration-s", type=float, default=None, help="default 60 s")
    p.add_argument("--rate-hz", type=float, default=18.0)
    p.add_argument(
        "--amplitude-mm", type=float, default=None, help="custom mode stroke (default 20.8 mm)"
    )
    p.add_argument(
        "--frequency-hz", type=float, default=None, help="custom mode frequency (default 0.1 Hz)"
    )
    p.add_argument("--seed", type=int, default=1)
    p.add_argument(
        "--ideal",
        action="store_true",
        help="no parameter perturbation, noise, quantisation or delay",
    )
    p.add_argument(
        "--delay-steps", type=int, default=0, help="the simulated sensor's true delay (periods)"
    )
    p.add_argument(
        "--assumed-delay-steps",
        type=float,
        default=None,
        help="the delay the controller compensates, in periods (default: what the rig declares; "
        "0 with --delay-steps 2 simulates an unmodelled delay)",
    )
    p.add_argument(
        "--law",
        choices=LAWS,
        default="offset-free",
        help="inner loop: offset-free (default) or the paper-literal FT-SDRE",
    )
    p.add_argument(
        "--valve",
        choices=VALVE_MODELS,
        default="proportional",
        help="valve path (hardware/simulated/EFFECTS.md); default proportional",
    )
    p.add_argument(
        "--valve-flow-lag-ms",
        type=float,
        default=50.0,
        help="solenoid/pwm: fill/exhaust time constant of an open valve",
    )
    p.add_argument("--valve-band-kpa", type=float, default=3.0, help="solenoid hold band")
    p.add_argument(
        "--valve-clock-ms",
        type=float,
        default=None,
        help="solenoid switching clock (default: once per control period)",
    )
    p.add_argument(
        "--supply-kpa",
        type=float,
        default=None,
        help="solenoid/pwm pressure line (default: the rig's upper limit)",
    )
    p.add_argument(
        "--vacuum-kpa",
        type=float,
        default=None,
        help="solenoid/pwm vacuum line (default: the rig's lower limit)",
    )
    p.add_argument("--min-pulse-ms", type=float, default=0.0, help="pwm shortest valve pulse")
    p.add_argument("--stiction-n", type=float, default=0.0, help="tip breakaway friction F_s")
    p.add_argument("--coulomb-n", type=float, default=0.0, help="tip kinetic friction F_c")
    p.add_argument(
        "--latency-ms",
        type=float,
        default=0.0,
        help="command latency within the period (reading to valves)",
    )
    p.add_argument(
        "--threshold-n",
        type=float,
        default=None,
        help="force threshold (default: half the peak mean force of the first run)",
    )
    p.add_argument(
        "--stiffness-n-per-m",
        type=float,
        default=None,
        help="admittance stiffness K_a (default 1000)",
    )
    p.add_argument("--rig", choices=("sim", "serial"), default="sim")
    p.add_argument("--port", default=None, help="serial port or pyserial URL for --rig serial")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--csv", type=Path, default=None, help="write every sample to this CSV")


def run_request(args: argparse.Namespace) -> RunCreate:
    """The command line as a run request: the same request the service takes."""
    trajectory: dict[str, Any] = {}
    if args.amplitude_mm is not None:
        trajectory["amplitude_mm"] = args.amplitude_mm
    if args.frequency_hz is not None:
        trajectory["frequency_hz"] = args.frequency_hz
    admittance = {}
    if args.stiffness_n_per_m is not None:
        admittance["stiffness_n_per_m"] = args.stiffness_n_per_m
    controller: dict[str, Any] = {"law": args.law}
    if args.assumed_delay_steps is not None:
        controller["assumed_delay_s"] = args.assumed_delay_steps / args.rate_hz
    options = asdict(simulation_options(args))
    body: dict[str, Any] = {
        "object": args.object,
        "realtime": False,
        "rate_hz": args.rate_hz,
        "admittance": admittance or None,
        "controller": controller,
        "simulation": {"seed": args.seed, "options": options},
    }
    if args.protocol is None:
        body |= {"mode": args.mode or "custom", "duration_s": args.duration_s or 60.0}
        body["trajectory"] = trajectory or None
    elif trajectory or args.mode is not None or args.duration_s is not None:
        raise ValueError(
            "--mode, --duration-s, --amplitude-mm, --frequency-hz: a protocol's steps set them"
        )
    else:
        body["protocol"] = load_protocol(args.protocol).model_dump(mode="json")
    return RunCreate.model_validate(body)


def resolved(args: argparse.Namespace) -> RunConfig:
    """The RunConfig of the command line, by the service's own resolver."""
    try:
        request = run_request(args)
    except ValidationError as exc:
        raise ValueError(readable(exc)) from None
    return resolve(request, ServiceDefaults(rig=args.rig, rate_hz=args.rate_hz), NoLookups())


def rig_factory(args: argparse.Namespace, config: RunConfig) -> Callable[[], Rig]:
    if args.rig == "serial":
        if not args.port:
            raise ValueError("--rig serial needs --port PORT")
        from hardware.serial.rig import SerialRig

        limits = config.limits
        return lambda: SerialRig(
            args.port,
            force_limit_n=limits.force_limit_n,
            pressure_min_pa=limits.pressure_min_pa,
            pressure_max_pa=limits.pressure_max_pa,
        )
    return lambda: simulated_rig(config)


def simulation_options(args: argparse.Namespace) -> SimulationOptions:
    """The simulated rig's options from the command line (effects off unless asked for)."""
    kpa = lambda v: None if v is None else v * 1e3  # noqa: E731
    valve = ValveOptions(
        model=args.valve,
        band_pa=args.valve_band_kpa * 1e3,
        switch_period_s=None if args.valve_clock_ms is None else args.valve_clock_ms * 1e-3,
        flow_lag_s=args.valve_flow_lag_ms * 1e-3,
        supply_pa=kpa(args.supply_kpa),
        vacuum_pa=kpa(args.vacuum_kpa),
        min_pulse_s=args.min_pulse_ms * 1e-3,
    )
    options = SimulationOptions(
        delay_steps=args.delay_steps,
        valve=valve,
        stiction_n=args.stiction_n,
        coulomb_n=args.coulomb_n,
        command_latency_s=args.latency_ms * 1e-3,
    )
    return options.ideal() if args.ideal else options


def _config(args: argparse.Namespace, config: RunConfig, result: RunResult) -> dict[str, Any]:
    """The run's RunConfig (with its own admittance flag) and the threshold it was scored at."""
    out = config.model_copy(
        update={
            "admittance": config.admittance.model_copy(
                update={"enabled": result.settings.admittance_enabled}
            )
        }
    ).to_dict()
    out["port"] = args.port
    out["force_threshold_n"] = None if result.metrics is None else result.metrics.force_threshold_n
    return out


def _clean(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else x


def to_json(
    args: argparse.Namespace, config: RunConfig, results: dict[str, RunResult]
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for label, r in results.items():
        if r.metrics is None:  # too short to score: every metric null, and why
            entry: dict[str, Any] = dict.fromkeys(METRIC_NAMES)
            entry |= {"per_bellow": None, "force_threshold_n": None, "metrics_unavailable": r.why}
        else:
            entry = {k: _clean(v) for k, v in r.metrics.mean.items()}
            entry["per_bellow"] = {k: v.tolist() for k, v in r.metrics.per_bellow.items()}
            entry["force_threshold_n"] = r.metrics.force_threshold_n
        entry["samples"] = len(r.recording)
        entry["wall_s"] = r.wall_s
        entry["achieved_rate_hz"] = r.achieved_rate_hz
        entry["dropped_frames"] = r.dropped_frames
        entry["config"] = _config(args, config, r)
        out[label] = entry
    if "off" in results and "on" in results:
        out["change_pct"] = {k: _clean(v) for k, v in change_pct(results).items()}
    first = next(iter(results.values()))
    out["config"] = _config(args, config, first)
    return out


def _mean(result: RunResult, name: str, factor: float) -> float | None:
    return None if result.metrics is None else result.metrics.mean[name] * factor


def _fmt(x: float | None, width: int = 10) -> str:
    return f"{'n/a':>{width}}" if x is None else f"{x:>{width}.4g}"


def print_table(
    args: argparse.Namespace, config: RunConfig, results: dict[str, RunResult], out: TextIO
) -> None:
    labels = list(results)
    first = results[labels[0]]
    threshold = "n/a" if first.metrics is None else f"{first.metrics.force_threshold_n:.4g} N"
    out.write(
        f"object {args.object}, mode {args.mode or 'custom'}, {args.rate_hz:g} Hz, "
        f"{config.duration_s:g} s, threshold {threshold}, first cycle discarded\n"
    )
    if first.metrics is None:
        out.write(f"no metrics: {first.why}\n")
    change = change_pct(results) if len(labels) == 2 else {}
    head = f"{'metric':<26}" + "".join(f"{lab:>10}" for lab in labels)
    out.write(head + (f"{'change %':>10}" if change else "") + "\n")
    for name in METRIC_NAMES:
        label, factor, unit = DISPLAY[name]
        row = f"{label + ' (' + unit + ')':<26}"
        row += "".join(_fmt(_mean(results[lab], name, factor)) for lab in labels)
        if change:
            row += _fmt(change[name])
        out.write(row + "\n")
    for lab in labels:
        r = results[lab]
        # the loop's own rate and speed; the wall time adds the controller's set-up and check
        loop_s = len(r.recording) / r.achieved_rate_hz
        out.write(
            f"run {lab}: {len(r.recording)} steps in {r.wall_s:.2f} s wall, {loop_s:.2f} s of "
            f"them stepping ({r.achieved_rate_hz:.0f} Hz, {config.duration_s / loop_s:.0f}x real "
            "time; the rest is the controller's set-up and pre-run check)\n"
        )
    paper = PAPER_RESULTS.get(args.object)
    if paper is not None and change and first.metrics is not None:
        _print_paper(paper, results, change, out)


def _print_paper(
    paper: Any, results: dict[str, RunResult], change: dict[str, float | None], out: TextIO
) -> None:
    off, on = results["off"].metrics, results["on"].metrics
    assert off is not None and on is not None  # print_table shows the paper for scored runs
    out.write("\npaper (Tables 3 and 4) beside this run\n")
    out.write(f"{'':<26}{'paper':>12}{'here':>12}\n")
    rows = [
        (
            "mean force off (N)",
            f"{paper.mean_force_off_n:.4f}",
            f"{off.mean['mean_force_n']:.4f}",
        ),
        (
            "mean force on (N)",
            f"{paper.mean_force_on_n:.4f}",
            f"{on.mean['mean_force_n']:.4f}",
        ),
        ("mean force change %", f"{paper.mean_force_change_pct:.1f}", _pct(change["mean_force_n"])),
        ("RMS force change %", f"{paper.rms_force_change_pct:.1f}", _pct(change["rms_force_n"])),
        (
            "time above change %",
            "{:.0f} to {:.0f}".format(*paper.time_above_change_pct),
            _pct(change["time_above_s"]),
        ),
        (
            "cycle freq change %",
            paper.cycle_freq_text(),
            _pct(change["cycle_freq_hz"]),
        ),
    ]
    for label, a, b in rows:
        out.write(f"{label:<26}{a:>12}{b:>12}\n")


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.1f}"


def write_csv(path: Path, results: dict[str, RunResult]) -> None:
    """One row per control step and run: run, step, t_s, then each field per bellow (SI units),
    by the service's CSV writer (backend.storage.exports)."""
    write_recordings_csv(
        path, {k: (r.recording.t_s, r.recording.fields) for k, r in results.items()}
    )


class TerminalProgress:
    """A one-line progress bar on stderr, only when stderr is a terminal."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.enabled = stream.isatty()

    def __call__(self, label: str, k: int, n: int) -> None:
        if not self.enabled:
            return
        width = 30
        done = int(width * k / n)
        self.stream.write(f"\r  run {label:<4} [{'#' * done}{'.' * (width - done)}] {k}/{n}")
        if k == n:
            self.stream.write("\n")
        self.stream.flush()


def run(args: argparse.Namespace) -> int:
    config = resolved(args)
    progress = None if args.json else TerminalProgress(sys.stderr)
    if config.protocol is not None:
        if args.admittance is not None:
            raise ValueError("--admittance: a protocol's steps set the admittance")
        return protocol_run.run(args, config, rig_factory(args, config), progress)
    results = run_experiment(
        rig_factory(args, config),
        loop_settings(config),
        args.admittance or "compare",
        threshold_n=args.threshold_n,
        progress=progress,
    )
    if args.csv is not None:
        write_csv(args.csv, results)
    if args.json:
        json.dump(to_json(args, config, results), sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print_table(args, config, results, sys.stdout)
    return 0
