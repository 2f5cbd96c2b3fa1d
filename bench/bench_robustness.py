"""Robustness of the inner loop: the offset-free law beside the paper-literal one, in one run.

Cases: the ideal plant, the default twin (±3 % per bellow, noise, quantisation), the 16 corners of
±30 % on k (k0 and k2), c, A_b and τ_p, a sensing delay of 0–3 periods (declared, so the
offset-free law compensates it), on/off solenoid and PWM valves behind the regulators, and tip
stiction; each at 18 and 100 Hz. Every run is the paper's trajectory (20.8 mm, 0.1 Hz) into the
round gelatin with admittance off, 30 s, seed 1; the first period is discarded. A design the
pre-run check refuses is run anyway (marked `refused`) to show what the check protects from.

Printed per case: tracking RMS and max against x_d (mm), mean and peak force (N). Nothing is
asserted. `.venv/bin/python bench/bench_robustness.py` (about 3 min on 2 idle cores).
"""

from __future__ import annotations

import itertools
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from controller.laws.design import UnstableDesignError
from hardware.errors import SafetyLimitError
from hardware.simulated.actuator import ValveOptions
from hardware.simulated.rig import SimulatedRig, SimulationOptions
from loop.closed_loop import LoopSettings, run_closed_loop

LAWS = ("offset-free", "paper")
RATES = (18.0, 100.0)
DURATION_S = 30.0


@dataclass(frozen=True)
class Case:
    name: str
    options: SimulationOptions = field(default_factory=SimulationOptions)


def cases() -> list[Case]:
    default = SimulationOptions()
    out = [Case("ideal", default.ideal()), Case("default twin", default)]
    for k, c, a, t in itertools.product((0.7, 1.3), repeat=4):
        label = f"k{k:.1f} c{c:.1f} A{a:.1f} tau{t:.1f}"
        scaled = replace(default, stiffness_scale=k, damping_scale=c, area_scale=a, lag_scale=t)
        out.append(Case(label, scaled))
    out += [Case(f"delay {d} periods", replace(default, delay_steps=d)) for d in range(4)]
    out += [
        Case("solenoid valves", replace(default, valve=ValveOptions(model="solenoid"))),
        Case("PWM valves", replace(default, valve=ValveOptions(model="pwm"))),
        Case("stiction 0.05 N", replace(default, stiction_n=0.05, coulomb_n=0.035)),
    ]
    return out


def run_case(args: tuple[Case, float, str]) -> tuple[str, float, str, str, list[float]]:
    case, rate, law = args
    settings = LoopSettings(rate_hz=rate, duration_s=DURATION_S, admittance_enabled=False, law=law)
    note = ""
    rig = SimulatedRig("gelatin-round", seed=1, options=case.options)
    try:
        try:
            rec = run_closed_loop(rig, settings)
        except UnstableDesignError:
            note = "refused"
            rig = SimulatedRig("gelatin-round", seed=1, options=case.options)
            rec = run_closed_loop(rig, settings, check_stability=False)
    except SafetyLimitError:
        return case.name, rate, law, (note + " force limit").strip(), [np.nan] * 4
    keep = rec.t_s >= settings.trajectory.period_s
    error = rec["disp_m"][keep] - rec["ref_m"][keep]
    force = rec["force_n"][keep]
    figures = [
        float(np.sqrt(np.mean(error**2)) * 1e3),
        float(np.abs(error).max() * 1e3),
        float(force.mean()),
        float(force.max()),
    ]
    return case.name, rate, law, note, figures


def main() -> int:
    jobs = [(c, r, law) for c in cases() for r in RATES for law in LAWS]
    with ProcessPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(run_case, jobs))
    print(
        "== robustness: paper trajectory into the round gelatin, admittance off, 30 s, seed 1\n"
        "   tracking RMS / max vs x_d (mm), mean / peak force (N); refused = the pre-run check "
        "refuses it (run anyway)"
    )
    header = f"{'case':<26}{'Hz':>5}"
    for law in LAWS:
        header += f" | {law + ': RMS  max  mean  peak':>33}"
    print(header)
    table: dict[tuple[str, float], dict[str, tuple[str, list[float]]]] = {}
    for name, rate, law, note, figures in results:
        table.setdefault((name, rate), {})[law] = (note, figures)
    for (name, rate), by_law in table.items():
        row = f"{name:<26}{rate:5.0f}"
        for law in LAWS:
            note, f = by_law[law]
            cells = " ".join("  nan" if np.isnan(v) else f"{v:5.2f}" for v in f)
            row += f" | {cells:>24} {note:>8}"
        print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
