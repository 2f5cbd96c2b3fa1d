"""Identification on hidden truth, ten seeds (figures printed, nothing asserted).

Each seed is a simulated rig whose bellows are perturbed by up to ±30 % (unknown to the fit),
with sensor noise and quantisation. One `identify` run (60 s at 100 Hz, multisine) is fitted;
printed per seed: the worst error of the parameters the data identify (mechanics as ratios to
A_b, the regulator as it is), how many were identified, the time the fit took, the tracking RMS
of the paper's trajectory into the round gelatin with the default model and with the identified
profile (same rig), the same in free space, and the overlay NRMSE of that run against its twin
on a rig set to the profile (worst bellow). Into the gel also two models no identification
gives, to tell an identification error from what the data cannot show: "ideal", the rig's
exact free-space ratios k/A_b, c/A_b, m/A_b, k2/A_b and τ_p on the geometry's A_b (the best a
free-space identification can be), and "truth", the rig's own parameters, A_b included; and
the share of the default model's squared tracking error from the steps in contact (F > 5 mN).
`.venv/bin/python bench/bench_identification.py` (about 4 min).
"""

from __future__ import annotations

import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from controller.identification.common import nrmse
from controller.identification.excitation import identification_wave
from controller.identification.rig_profile import identify
from controller.model.params import BellowParams
from controller.motion.trajectory import custom
from hardware.simulated.rig import SimulatedRig, SimulationOptions
from loop.closed_loop import LoopSettings, run_closed_loop

DESIGN = BellowParams(travel_max_m=31.2e-3)
HIDDEN = SimulationOptions(perturbation=0.3)
RATE_HZ = 100.0
RATIO_OF = {"pressure_lag_s": False, "regulator_gain": False}
TRUE_FIELDS = ("mass_kg", "stiffness_n_per_m", "hardening_n_per_m3", "damping_n_s_per_m")
#: A contact force above this (N) counts as a step in contact.
CONTACT_N = 5e-3


def true_models(rig: SimulatedRig, area: str) -> tuple[BellowParams, ...]:
    """The rig's own bellows ("truth": its A_b too), or its ratios to A_b on the design A_b
    ("ideal": what a free-space identification finds at best)."""
    models = []
    for i in range(5):
        a_true = float(rig.area_m2[i])
        a = a_true if area == "truth" else DESIGN.area_m2
        values = {f: float(getattr(rig, f)[i]) * a / a_true for f in TRUE_FIELDS}
        models.append(
            replace(DESIGN, area_m2=a, pressure_lag_s=float(rig.pressure_lag_s[i]), **values)
        )
    return tuple(models)


def one_seed(seed: int) -> dict[str, float]:
    rig = SimulatedRig("none", seed=seed, options=HIDDEN)
    wave = identification_wave(DESIGN, RATE_HZ, seed=seed)
    rec = run_closed_loop(
        rig,
        LoopSettings(rate_hz=RATE_HZ, duration_s=60.0, trajectory=wave, admittance_enabled=False),
    )
    t0 = time.perf_counter()
    ident = identify(
        1 / RATE_HZ,
        rec["pressure_cmd_pa"],
        rec["disp_m"],
        rec["force_n"],
        rec["pressure_pa"],
        DESIGN,
    )
    fit_s = time.perf_counter() - t0
    worst, n_id, n_all = 0.0, 0, 0
    for i, b in enumerate(ident.bellows):
        for name, source in b.sources.items():
            if name in ("regulator_offset_pa", "area_m2"):
                continue
            n_all += 1
            if source != "data":
                continue
            n_id += 1
            est = getattr(b.params, name)
            truth = getattr(rig, name)[i]
            if RATIO_OF.get(name, True):
                est, truth = est / b.params.area_m2, truth / rig.area_m2[i]
            worst = max(worst, abs(est / truth - 1))

    def paper(rig: SimulatedRig, model=None):  # type: ignore[no-untyped-def]
        s = LoopSettings(
            duration_s=60.0, trajectory=custom(), admittance_enabled=False, model=model
        )
        return run_closed_loop(rig, s)

    measured = paper(SimulatedRig("gelatin-round", seed=seed, options=HIDDEN))
    tuned = paper(SimulatedRig("gelatin-round", seed=seed, options=HIDDEN), ident.models)
    gel_ideal = paper(
        SimulatedRig("gelatin-round", seed=seed, options=HIDDEN), true_models(rig, "ideal")
    )
    gel_truth = paper(
        SimulatedRig("gelatin-round", seed=seed, options=HIDDEN), true_models(rig, "truth")
    )
    free_default = paper(SimulatedRig("none", seed=seed, options=HIDDEN))
    free_tuned = paper(SimulatedRig("none", seed=seed, options=HIDDEN), ident.models)
    twin = paper(SimulatedRig("gelatin-round", seed=seed + 1000, models=ident.models))
    keep = measured.t_s >= 10.0

    def rms(r):  # type: ignore[no-untyped-def]
        return float(np.sqrt(np.mean((r["disp_m"] - r["ref_m"])[keep] ** 2)) * 1e3)

    error = (measured["disp_m"] - measured["ref_m"])[keep] ** 2
    contact = measured["force_n"][keep] > CONTACT_N
    x_n = max(nrmse(measured["disp_m"][keep, i], twin["disp_m"][keep, i]) for i in range(5))
    f_n = max(nrmse(measured["force_n"][keep, i], twin["force_n"][keep, i]) for i in range(5))
    return {
        "seed": seed,
        "worst_pct": 100 * worst,
        "identified": n_id,
        "of": n_all,
        "fit_s": fit_s,
        "rms_default_mm": rms(measured),
        "rms_profile_mm": rms(tuned),
        "rms_ideal_mm": rms(gel_ideal),
        "rms_truth_mm": rms(gel_truth),
        "contact_share": float(error[contact].sum() / error.sum()),
        "free_default_mm": rms(free_default),
        "free_profile_mm": rms(free_tuned),
        "nrmse_x_pct": 100 * x_n,
        "nrmse_f_pct": 100 * f_n,
    }


def main() -> int:
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows = list(pool.map(one_seed, range(101, 111)))
    print("== identification on hidden truth (±30 % bellows, noise, quantisation), 10 seeds")
    print(
        f"{'seed':>5}{'worst err %':>12}{'identified':>12}{'fit s':>7}{'gel default':>13}"
        f"{'gel profile':>13}{'gel ideal':>11}{'gel truth':>11}{'contact':>9}"
        f"{'free default':>14}{'free profile':>14}{'overlay x %':>13}{'overlay F %':>13}"
    )
    for r in rows:
        print(
            f"{r['seed']:>5}{r['worst_pct']:12.2f}{r['identified']:>7}/{r['of']:<4}"
            f"{r['fit_s']:7.2f}{r['rms_default_mm']:11.3f}mm{r['rms_profile_mm']:11.3f}mm"
            f"{r['rms_ideal_mm']:9.3f}mm{r['rms_truth_mm']:9.3f}mm{100 * r['contact_share']:8.0f}%"
            f"{r['free_default_mm']:12.3f}mm{r['free_profile_mm']:12.3f}mm"
            f"{r['nrmse_x_pct']:13.2f}{r['nrmse_f_pct']:13.2f}"
        )
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0] if k != "seed"}
    print(
        f"median: worst error {med['worst_pct']:.2f} %, fit {med['fit_s']:.2f} s, tracking "
        f"into the gel {med['rms_default_mm']:.3f} -> {med['rms_profile_mm']:.3f} mm, in free "
        f"space {med['free_default_mm']:.3f} -> {med['free_profile_mm']:.3f} mm, overlay NRMSE "
        f"x {med['nrmse_x_pct']:.2f} %, F {med['nrmse_f_pct']:.2f} % (targets: 5 %, 5 %, 10 %)"
    )
    better_gel = sum(r["rms_profile_mm"] < r["rms_default_mm"] for r in rows)
    better_free = sum(r["free_profile_mm"] < r["free_default_mm"] for r in rows)
    truth_gel = sum(r["rms_truth_mm"] < r["rms_default_mm"] for r in rows)
    off_ideal = max(abs(r["rms_profile_mm"] - r["rms_ideal_mm"]) for r in rows)
    print(
        f"the profile tracks better on {better_free}/{len(rows)} seeds in free space and "
        f"{better_gel}/{len(rows)} into the gel; into the gel the profile is within "
        f"{1e3 * off_ideal:.1f} µm of the ideal free-space model on every seed, the rig's own "
        f"parameters (A_b too) beat the defaults on {truth_gel}/{len(rows)}, and the steps in "
        f"contact hold {100 * min(r['contact_share'] for r in rows):.0f}-"
        f"{100 * max(r['contact_share'] for r in rows):.0f} % of the default's squared error: "
        "the contact, which no bellow model holds, decides there"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
