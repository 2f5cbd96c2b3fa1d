"""`antrum simulate --protocol`: one run of a protocol on the rig, its metrics step by step.

No operator is at a simulation, so each hold that waits for one is continued after its
expected_s (controller.motion.protocol.as_expected, what the preview shows). Each step is
scored as a stored run's steps are (backend.analysis.step_metrics): over its own span, its first
reference period discarded, at the whole run's force threshold.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from dataclasses import replace
from typing import Any, TextIO

from backend.analysis.metrics import metrics_json
from backend.runconfig.build import loop_settings
from backend.runconfig.model import RunConfig
from backend.storage.exports import write_recordings_csv
from controller.evaluation.metrics import RunMetrics
from controller.motion.protocol import as_expected, step_seed, step_starts
from hardware.rig import Rig
from loop.closed_loop import Recording
from loop.experiment import Progress, run_once, score


def step_rows(
    recording: Recording, config: RunConfig, starts: list[int], threshold_n: float | None
) -> list[dict[str, Any]]:
    """One row per step: index, name, kind, start_s, end_s, metrics (or why they are not)."""
    assert config.protocol is not None
    dt = 1.0 / config.rate_hz
    rows = []
    for i, step in enumerate(config.protocol.steps):
        first, end = starts[i], min(starts[i + 1], len(recording))
        row: dict[str, Any] = {
            "index": i, "name": step.name, "kind": step.kind,
            "start_s": first * dt, "end_s": end * dt,
        }  # fmt: skip
        window = slice(first, end)
        part = Recording(recording.t_s[window], {k: v[window] for k, v in recording.fields.items()})
        period_s = step.wave(step_seed(config.simulation.seed, i)).period_s
        try:
            if len(part) < 2:
                raise ValueError("the step ran fewer than two control steps")
            row["metrics"] = metrics_json(score(part, period_s, threshold_n))
        except ValueError as exc:
            row["metrics"] = {"unavailable": str(exc)}
        rows.append(row)
    return rows


def _whole(recording: Recording, config: RunConfig, threshold_n: float | None) -> RunMetrics | str:
    try:
        return score(recording, config.trajectory.period_s, threshold_n)
    except ValueError as exc:
        return str(exc)


def _mm(metrics: dict[str, Any], name: str, factor: float = 1.0) -> str:
    value = metrics.get(name)
    return f"{'n/a':>11}" if value is None else f"{value * factor:>11.4g}"


def print_steps(rows: list[dict[str, Any]], header: str, out: TextIO) -> None:
    out.write(header + "\n")
    out.write(f"{'step':<22}{'start s':>9}{'end s':>9}{'mean F (N)':>11}{'RMS F (N)':>11}"
              f"{'track (mm)':>11}\n")  # fmt: skip
    for row in rows:
        m = row["metrics"]
        out.write(f"{row['name']:<22}{row['start_s']:>9.1f}{row['end_s']:>9.1f}")
        if "unavailable" in m:
            out.write(f"  {m['unavailable']}\n")
            continue
        out.write(
            _mm(m, "mean_force_n") + _mm(m, "rms_force_n") + _mm(m, "tracking_rms_m", 1e3) + "\n"
        )


def run(
    args: argparse.Namespace,
    config: RunConfig,
    make_rig: Callable[[], Rig],
    progress: Progress | None,
) -> int:
    assert config.protocol is not None
    protocol = as_expected(config.protocol.run_protocol())
    rate = config.rate_hz
    base = loop_settings(config)
    settings = replace(base, protocol=protocol, duration_s=protocol.longest_steps(rate) / rate)
    rig = make_rig()
    try:
        recording, wall_s, achieved_hz, dropped = run_once(rig, settings, "protocol", progress)
    finally:
        rig.close()
    whole = _whole(recording, config, args.threshold_n)
    threshold = whole.force_threshold_n if isinstance(whole, RunMetrics) else args.threshold_n
    rows = step_rows(recording, config, step_starts(protocol, rate), threshold)
    if args.csv is not None:
        write_recordings_csv(args.csv, {"protocol": (recording.t_s, recording.fields)})
    summary = {
        "protocol": config.protocol.name,
        "compressed": config.protocol.compressed,
        "samples": len(recording),
        "wall_s": wall_s,
        "achieved_rate_hz": achieved_hz,
        "dropped_frames": dropped,
    }
    if args.json:
        out = {
            **summary,
            "whole": metrics_json(whole)
            if isinstance(whole, RunMetrics)
            else {"unavailable": whole},
            "steps": rows,
            "config": config.to_dict(),
        }
        json.dump(out, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
        return 0
    header = (
        f"protocol {config.protocol.name}, object {args.object}, {rate:g} Hz, "
        f"{len(recording) / rate:g} s, threshold {threshold or math.nan:.4g} N, each step's "
        "first cycle discarded"
    )
    print_steps(rows, header, sys.stdout)
    sys.stdout.write(
        f"{len(recording)} steps in {wall_s:.1f} s wall ({achieved_hz:.0f} Hz, "
        f"{len(recording) / rate / wall_s:.0f}x real time)\n"
    )
    return 0
