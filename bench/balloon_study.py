"""The balloon study: each actuator effect of the simulated rig, alone and combined, on all objects.

For every effect setting and object, one paper comparison (admittance off, then on, 60 s at 18 Hz,
seed 1, both runs scored at one threshold) with the default admittance gains and FT-SDRE weights.
Prints the table of hardware/simulated/EFFECTS.md, then a diagnostic (not a proposal: the gains are
fixed) of how soft the admittance spring K_a would have to be to give the paper's balloon figure.

    .venv/bin/python bench/balloon_study.py [--seed 1] [--duration-s 60] [--workers 2]
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from multiprocessing import Pool

from controller.admittance import AdmittanceGains
from controller.paper import PAPER_RESULTS
from hardware.closed_loop import LoopSettings
from hardware.experiment import change_pct, run_experiment
from hardware.simulated.actuator import ValveOptions
from hardware.simulated.rig import SimulatedRig, SimulationOptions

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
    "combo: solenoid tf150 + stic 0.02 + lat 10ms + delay 1": replace(
        _D,
        valve=ValveOptions("solenoid", flow_lag_s=0.15),
        stiction_n=0.02,
        coulomb_n=0.014,
        command_latency_s=0.01,
        delay_steps=1,
    ),
}
KEYS = ("mean_force_n", "rms_force_n", "time_above_s", "cycle_freq_hz")
Row = tuple[str, str, float, float, dict[str, float | None]]


def compare(job: tuple[str, str, SimulationOptions, LoopSettings, int]) -> Row:
    """One off/on comparison: (label, object, mean off (N), mean on (N), change % by metric)."""
    label, obj, options, settings, seed = job
    results = run_experiment(
        lambda: SimulatedRig(obj, seed=seed, options=options), settings, "compare"
    )
    off, on = results["off"].metrics.mean, results["on"].metrics.mean
    return label, obj, off["mean_force_n"], on["mean_force_n"], change_pct(results)


def _pct(x: float | None) -> str:
    return f"{'n/a':>8}" if x is None else f"{x:>8.1f}"


def print_rows(rows: list[Row]) -> None:
    print(
        f"| {'effect':<54} | {'object':<17} | off N  | on N   | mean % |  RMS % | above % | "
        "cycle % |"
    )
    print("|" + "|".join("-" * w for w in (56, 19, 8, 8, 8, 8, 9, 9)) + "|")
    for label, obj, off, on, ch in rows:
        cells = "|".join(_pct(ch[k]) for k in KEYS)
        print(f"| {label:<54} | {obj:<17} | {off:.4f} | {on:.4f} |{cells} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    settings = LoopSettings(duration_s=args.duration_s)
    jobs = [
        (label, obj, opts, settings, args.seed)
        for label, opts in EFFECTS.items()
        for obj in OBJECTS
    ]
    diag = []
    for k in (1000.0, 400.0, 200.0, 100.0):
        gains = AdmittanceGains(stiffness_n_per_m=k, damping_n_s_per_m=1.4 * math.sqrt(10.0 * k))
        diag.append(
            (
                f"K_a {k:g} N/m, zeta 0.7 (diagnostic)",
                "balloon",
                _D,
                replace(settings, gains=gains),
                args.seed,
            )
        )
    with Pool(args.workers) as pool:
        rows = pool.map(compare, jobs + diag)
    print_rows(rows[: len(jobs)])
    print(
        "\npaper: "
        + "; ".join(
            f"{o} {p.mean_force_off_n:.4f} N, {p.mean_force_change_pct:+.1f} % mean, "
            f"{p.rms_force_change_pct:+.1f} % RMS"
            for o, p in PAPER_RESULTS.items()
        )
        + "; time above -39 to -35 %, cycle freq +110 to +121 %"
    )
    print("\nDiagnostic, default rig options, admittance stiffness varied (fixed in the project):")
    print_rows(rows[len(jobs) :])


if __name__ == "__main__":
    main()
