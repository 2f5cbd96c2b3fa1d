"""The balloon study: each actuator effect of the simulated rig, alone and combined, on all objects.

For every effect setting and object, the paper comparison (admittance off, then on, 60 s at 18 Hz,
both runs scored at one threshold) with the default admittance gains and FT-SDRE weights. The
balloon's closed loop is chaotic near its force peak (a 1-ulp change in its pressure moves the
seed-1 figure by several points), so balloon rows are the mean ± sd over `--seeds` seeds; the
gelatins use the first seed. Prints the table of hardware/simulated/EFFECTS.md, then a diagnostic
(not a proposal: the gains are fixed) of how soft the admittance spring K_a would have to be.

    .venv/bin/python bench/balloon_study.py [--seed 1] [--seeds 3] [--duration-s 60] [--workers 2]
"""

from __future__ import annotations

import argparse
import math
import statistics
from dataclasses import replace
from multiprocessing import Pool

from controller.evaluation.paper import PAPER_RESULTS
from controller.laws.admittance import AdmittanceGains
from hardware.simulated.actuator import ValveOptions
from hardware.simulated.objects import Balloon
from hardware.simulated.rig import SimulatedRig, SimulationOptions
from loop.closed_loop import LoopSettings
from loop.experiment import change_pct, run_experiment

OBJECTS = ("balloon", "gelatin-round", "gelatin-irregular")
_D = SimulationOptions()
#: The effect settings of the table: each alone at a plausible value, then the combination.
EFFECTS: dict[str, SimulationOptions] = {
    "default (all off)": _D,
    "solenoid/period tf150ms": replace(_D, valve=ValveOptions("solenoid", flow_lag_s=0.15)),
    "solenoid/period tf200ms 80/-20kPa": replace(
        _D, valve=ValveOptions("solenoid", flow_lag_s=0.2, supply_pa=80e3, vacuum_pa=-20e3)
    ),
    "pwm tf150ms 80/-20kPa": replace(
        _D, valve=ValveOptions("pwm", flow_lag_s=0.15, supply_pa=80e3, vacuum_pa=-20e3)
    ),
    "stiction 0.02 N / coulomb 0.014 N": replace(_D, stiction_n=0.02, coulomb_n=0.014),
    "stiction 0.1 N / coulomb 0.07 N": replace(_D, stiction_n=0.1, coulomb_n=0.07),
    "latency 10 ms + delay 1": replace(_D, command_latency_s=0.01, delay_steps=1),
    "delay 2": replace(_D, delay_steps=2),
    "combo: sol tf150 + stic 0.02 + lat 10 ms + delay 1": replace(
        _D,
        valve=ValveOptions("solenoid", flow_lag_s=0.15),
        stiction_n=0.02,
        coulomb_n=0.014,
        command_latency_s=0.01,
        delay_steps=1,
    ),
}
#: Balloon-side candidate (not an actuator effect): a membrane that stiffens once its bulge
#: reaches bulge_limit_v0 · V0, scored over several seeds because it makes the loop erratic.
STIFFENING: dict[str, Balloon] = {
    "balloon C15 knee0.7 Ck1.0": Balloon(
        compliance_v0_per_p0=15.0, bulge_limit_v0=0.7, stiff_compliance_v0_per_p0=1.0
    ),
    "balloon C15 knee0.8 Ck0.5": Balloon(
        compliance_v0_per_p0=15.0, bulge_limit_v0=0.8, stiff_compliance_v0_per_p0=0.5
    ),
}
KEYS = ("mean_force_n", "rms_force_n", "time_above_s", "cycle_freq_hz")
#: One comparison: off mean (N), on mean (N), then the change % of each of KEYS.
Figures = list[float]
Job = tuple[str, str | Balloon, SimulationOptions, LoopSettings, int]


def compare(job: Job) -> tuple[str, str, Figures]:
    """One off/on comparison: (label, object name, figures)."""
    label, obj, options, settings, seed = job
    results = run_experiment(
        lambda: SimulatedRig(obj, seed=seed, options=options), settings, "compare"
    )
    off, on = results["off"].metrics.mean, results["on"].metrics.mean
    change = change_pct(results)
    name = obj if isinstance(obj, str) else obj.name
    pct = [math.nan if change[k] is None else float(change[k]) for k in KEYS]  # type: ignore[arg-type]
    return label, name, [off["mean_force_n"], on["mean_force_n"], *pct]


def _cell(values: list[float], digits: int, width: int) -> str:
    mean = statistics.fmean(values)
    if len(values) == 1:
        return f"{mean:>{width}.{digits}f}"
    return f"{mean:.{digits}f}±{statistics.stdev(values):.{digits}f}".rjust(width)


def print_rows(rows: list[tuple[str, str, Figures]]) -> None:
    """One table row per (effect, object), averaging the figures of repeated seeds."""
    groups: dict[tuple[str, str], list[Figures]] = {}
    for label, obj, figures in rows:
        groups.setdefault((label, obj), []).append(figures)
    print(
        f"| {'effect':<50} | {'object':<17} | n | {'off N':>13} | {'on N':>13} | "
        f"{'mean %':>10} | {'RMS %':>10} | {'above %':>10} | {'cycle %':>10} |"
    )
    print("|" + "|".join("-" * w for w in (52, 19, 3, 15, 15, 12, 12, 12, 12)) + "|")
    for (label, obj), runs in groups.items():
        cols = list(zip(*runs, strict=True))
        cells = [_cell(list(cols[0]), 4, 13), _cell(list(cols[1]), 4, 13)]
        cells += [_cell(list(c), 1, 10) for c in cols[2:]]
        print(f"| {label:<50} | {obj:<17} | {len(runs)} | " + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=3, help="balloon seeds per row")
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    settings = LoopSettings(duration_s=args.duration_s)
    seeds = range(args.seed, args.seed + args.seeds)
    jobs: list[Job] = []
    for label, opts in EFFECTS.items():
        jobs += [(label, "balloon", opts, settings, s) for s in seeds]
        jobs += [(label, obj, opts, settings, args.seed) for obj in OBJECTS[1:]]
    stiff: list[Job] = [
        (label, b, _D, settings, s) for label, b in STIFFENING.items() for s in seeds
    ]
    diag: list[Job] = []
    for k in (400.0, 200.0, 100.0):
        gains = AdmittanceGains(stiffness_n_per_m=k, damping_n_s_per_m=1.4 * math.sqrt(10.0 * k))
        label = f"K_a {k:g} N/m, zeta 0.7 (diagnostic)"
        diag += [(label, "balloon", _D, replace(settings, gains=gains), s) for s in seeds]
    with Pool(args.workers) as pool:
        rows = pool.map(compare, jobs + stiff + diag)
    print_rows(rows[: len(jobs)])
    print("\nBalloon-side candidate (default rig options): strain-stiffening membrane")
    print_rows(rows[len(jobs) : len(jobs) + len(stiff)])
    print("\nDiagnostic, default rig options, admittance stiffness varied (fixed in the project):")
    print_rows(rows[len(jobs) + len(stiff) :])
    print(
        "\npaper: "
        + "; ".join(
            f"{o} {p.mean_force_off_n:.4f} N, {p.mean_force_change_pct:+.1f} % mean, "
            f"{p.rms_force_change_pct:+.1f} % RMS"
            for o, p in PAPER_RESULTS.items()
        )
        + "; time above -39 to -35 %, cycle freq +110 to +121 %"
    )


if __name__ == "__main__":
    main()
