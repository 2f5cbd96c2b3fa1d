"""What a comparison's columns are called, from what differs between the two runs' stored
RunConfigs, and the paper's Table 3/4 figures when the pair is the paper's own experiment.

The experimental factors are looked at in order (admittance on/off, its gains, the object, the
mode, the wave, the law, the control rate, the simulation seed); a column is labelled by every
factor that differs ("admittance off" / "admittance on", "K 1000 N/m" / "K 600 N/m", ...).
Differences outside them (duration, real time, limits, ...) are listed but not labels.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from backend.db.models import Run
from controller.evaluation.paper import PAPER_RESULTS

Config = dict[str, Any]

#: The gains a label names: config key, symbol, unit.
GAIN_SYMBOLS = (
    ("mass_kg", "M", "kg"),
    ("damping_n_s_per_m", "D", "N·s/m"),
    ("stiffness_n_per_m", "K", "N/m"),
    ("force_setpoint_n", "F_d", "N"),
)


@dataclass(frozen=True)
class Labels:
    baseline: str
    other: str
    #: The factors that differ (keys of FACTORS), then "also: <dotted paths>" of the rest.
    differs: list[str]


def _get(config: Config, *path: str) -> Any:
    node: Any = config
    for key in path:
        node = node.get(key) if isinstance(node, dict) else None
    return node


def _admittance(config: Config, _other: Config) -> str:
    off = _get(config, "admittance", "enabled") is False
    return "admittance off" if off else "admittance on"


def _gains(config: Config, other: Config) -> str:
    mine = _get(config, "admittance", "gains") or {}
    theirs = _get(other, "admittance", "gains") or {}
    parts = [
        f"{symbol} {mine.get(key):g} {unit}"
        for key, symbol, unit in GAIN_SYMBOLS
        if mine.get(key) != theirs.get(key) and isinstance(mine.get(key), int | float)
    ]
    if mine.get("dead_zone") != theirs.get("dead_zone"):
        parts.append("dead zone" if mine.get("dead_zone") else "no dead zone")
    return ", ".join(parts)


def _object(config: Config, _other: Config) -> str:
    obj = _get(config, "object") or {}
    if obj.get("kind") == "calibration":
        return f"calibration:{obj.get('calibration_id')}"
    return str(obj.get("name", "?"))


def _wave(config: Config, _other: Config) -> str:
    wave = _get(config, "trajectory") or {}
    if "frequency_hz" in wave and "amplitude_m" in wave:
        return f"{wave['frequency_hz']:g} Hz, {1e3 * wave['amplitude_m']:g} mm"
    return str(wave.get("kind", "wave"))


#: factor -> (the config paths it covers, how a column names it)
FACTORS: dict[str, tuple[tuple[tuple[str, ...], ...], Callable[[Config, Config], str]]] = {
    "admittance": ((("admittance", "enabled"),), _admittance),
    "gains": ((("admittance", "gains"),), _gains),
    "object": ((("object",),), _object),
    "mode": ((("mode",),), lambda c, _o: f"{_get(c, 'mode')} mode"),
    "trajectory": ((("trajectory",),), _wave),
    "law": ((("controller", "law"),), lambda c, _o: f"{_get(c, 'controller', 'law')} law"),
    "rate": ((("rate_hz",),), lambda c, _o: f"{_get(c, 'rate_hz'):g} Hz"),
    "seed": ((("simulation", "seed"),), lambda c, _o: f"seed {_get(c, 'simulation', 'seed')}"),
}


def _leaf_paths(config: Any, prefix: tuple[str, ...] = ()) -> dict[tuple[str, ...], Any]:
    if not isinstance(config, dict):
        return {prefix: config}
    out: dict[tuple[str, ...], Any] = {}
    for key, value in config.items():
        out.update(_leaf_paths(value, (*prefix, str(key))))
    return out


def column_labels(baseline: Config, other: Config) -> Labels:
    """Labels of the baseline's and the other run's columns (module docstring)."""
    differs, names_base, names_other = [], [], []
    for factor, (paths, name) in FACTORS.items():
        if factor == "trajectory" and "mode" in differs:
            continue  # another mode is another wave: the mode names it
        if any(_get(baseline, *p) != _get(other, *p) for p in paths):
            differs.append(factor)
            names_base.append(name(baseline, other))
            names_other.append(name(other, baseline))
    covered = [p for paths, _ in FACTORS.values() for p in paths]
    leaves_b, leaves_o = _leaf_paths(baseline), _leaf_paths(other)
    rest = sorted(
        ".".join(path)
        for path in set(leaves_b) | set(leaves_o)
        if leaves_b.get(path) != leaves_o.get(path)
        and not any(path[: len(c)] == c for c in covered)
    )
    if rest:
        differs.append("also: " + ", ".join(rest))
    if not names_base:
        return Labels("baseline", "other", differs)
    return Labels(" · ".join(names_base), " · ".join(names_other), differs)


def paper_figures(baseline: Run, other: Run, differs: list[str]) -> dict[str, Any] | None:
    """The paper's Table 3/4 for the pair, when both ran the same paper object and the
    baseline ran without admittance and the other with it; else None (with a note when the
    object is the paper's but the pair is not its experiment)."""
    result = PAPER_RESULTS.get(baseline.object) if baseline.object == other.object else None
    if result is None:
        return None
    base_on = _get(baseline.config or {}, "admittance", "enabled")
    other_on = _get(other.config or {}, "admittance", "enabled")
    if not (base_on is False and other_on is not False and "admittance" in differs):
        return {
            "object": baseline.object,
            "applies": False,
            "note": "the paper's Tables 3 and 4 compare admittance off (baseline) with on",
        }
    cycle = result.cycle_freq_change_pct
    return {
        "object": baseline.object,
        "applies": True,
        "note": "",
        "metrics": {
            "mean_force_n": {
                "baseline": result.mean_force_off_n,
                "other": result.mean_force_on_n,
                "change_pct": result.mean_force_change_pct,
            },
            "rms_force_n": {"change_pct": result.rms_force_change_pct},
            "time_above_s": {"change_pct_range": list(result.time_above_change_pct)},
            "cycle_freq_hz": (
                {"change_pct_range": list(cycle)} if cycle is not None else {"not_reported": True}
            ),
        },
    }
