"""Benchmarks of the controller core and the simulated rig (figures printed, nothing asserted).

1. One control step for five bellows (admittance, observer and predictor, feed-forward and the
   FT-SDRE solve): the batched closed form against a baseline of five separate scipy solves per
   step, measured interleaved in the same run, for the offset-free and the paper law. Also the
   bare `finite_horizon_solution` call against the same baseline.
2. A 60 s five-bellow closed-loop simulation at 18 Hz and at 100 Hz: times faster than real time.
3. The digital twin of the paper: Tables 3 and 4 beside ours, same default gains for every object.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable

import numpy as np

from controller.evaluation.paper import PAPER_RESULTS, PAPER_RICCATI_S
from controller.laws.admittance import AdmittanceFilter, AdmittanceGains
from controller.laws.design import ControllerConfig
from controller.laws.ftsdre import finite_horizon_solution
from controller.laws.ftsdre_reference import solve_each
from controller.laws.reference import ReferencePoint
from controller.laws.tracking import Controller, make_controller
from controller.model.sdc import C_OUT, disturbance_matrix, input_matrix, state_matrix
from hardware.simulated.rig import SimulatedRig
from loop.closed_loop import LoopSettings, run_closed_loop
from loop.experiment import change_pct, run_experiment


def _median_us(fn: Callable[[], object], repeat: int) -> float:
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples) * 1e6


def control_step_figures(law: str, rounds: int = 11, per_round: int = 200) -> None:
    cfg = ControllerConfig(rate_hz=18.0, law=law)
    w = cfg.weights
    B = input_matrix(cfg.bellow)

    def baseline_solver(A, z, wd, tau):  # type: ignore[no-untyped-def]
        return solve_each(A, B, C_OUT, w.Q, w.R, w.terminal, z, wd, tau)

    rng = np.random.default_rng(0)
    states = [
        (rng.uniform(0, 20e-3, 5), rng.uniform(0, 0.3, 5), rng.uniform(0, 8e4, 5))
        for _ in range(64)
    ]

    def stepper(ctrl: Controller) -> Callable[[], None]:
        adm = AdmittanceFilter(AdmittanceGains(), cfg.dt_s)
        desired = ReferencePoint.at_rest(np.full(5, 10e-3))
        k = [0]

        def step() -> None:
            disp, force, press = states[k[0] % 64]
            adm.advance(force)
            now, nxt = desired.shifted(adm.offsets()), desired.shifted(adm.offsets_next())
            ctrl.step(k[0], disp, force, now, nxt, press)
            k[0] += 1

        return step

    fast = stepper(make_controller(cfg))
    slow = stepper(make_controller(cfg, solver=baseline_solver))
    A = state_matrix(cfg.bellow, np.linspace(0, 20e-3, 5))
    z = np.full((5, 2), 10e-3)
    wd = 0.2 * disturbance_matrix(cfg.bellow)[:, 0] * np.ones((5, 1))
    tau = np.full(5, 3.0)

    def fn_fast() -> None:
        finite_horizon_solution(A, B, C_OUT, w.Q, w.R, w.terminal, z, wd, tau)

    def fn_slow() -> None:
        solve_each(A, B, C_OUT, w.Q, w.R, w.terminal, z, wd, tau)

    med: dict[str, list[float]] = {name: [] for name in ("step", "step_base", "fn", "fn_base")}
    for _ in range(rounds):  # interleaved, so machine load hits both alike
        med["step"].append(_median_us(fast, per_round))
        med["step_base"].append(_median_us(slow, per_round // 10))
        med["fn"].append(_median_us(fn_fast, per_round))
        med["fn_base"].append(_median_us(fn_slow, per_round // 10))
    m = {k: statistics.median(v) for k, v in med.items()}
    step_ratio = statistics.median(
        b / f for b, f in zip(med["step_base"], med["step"], strict=True)
    )
    fn_ratio = statistics.median(b / f for b, f in zip(med["fn_base"], med["fn"], strict=True))
    print(f"== one control step, five bellows, {law} law (admittance + estimate + FT-SDRE)")
    print(f"batched closed form             median {m['step']:8.1f} µs")
    print(f"5 x scipy (ARE, Lyapunov, expm) median {m['step_base']:8.1f} µs")
    print(f"ratio (median of {rounds} interleaved rounds) {step_ratio:6.1f} x")
    print(
        f"finite_horizon_solution alone   median {m['fn']:8.1f} µs vs baseline "
        f"{m['fn_base']:.1f} µs -> {fn_ratio:.1f} x"
    )
    print(f"paper's host: five Riccati solves {PAPER_RICCATI_S['off'] * 1e3:.2f} ms per step")


def simulation_figures(repeat: int = 3) -> None:
    print("\n== 60 s five-bellow closed-loop simulation (gelatin-round, admittance on)")
    for rate, target in ((18.0, 60.0), (100.0, 30.0)):
        walls = []
        for seed in range(repeat):
            rig = SimulatedRig("gelatin-round", seed=seed)
            t0 = time.perf_counter()
            run_closed_loop(rig, LoopSettings(rate_hz=rate, duration_s=60.0))
            walls.append(time.perf_counter() - t0)
        wall = statistics.median(walls)
        print(
            f"{rate:5.0f} Hz control: median {wall:.3f} s wall -> {60.0 / wall:6.1f} x real time"
            f" (target >= {target:.0f} x)"
        )


def digital_twin() -> None:
    print("\n== digital twin: paper's trajectory (20.8 mm, 0.1 Hz), 18 Hz, default gains, 60 s")
    print(
        f"{'object':<18}{'':>6}{'off N':>9}{'on N':>9}{'mean %':>8}{'RMS %':>8}"
        f"{'above %':>9}{'cycle %':>9}"
    )
    settings = LoopSettings(rate_hz=18.0, duration_s=60.0)
    for name, paper in PAPER_RESULTS.items():
        res = run_experiment(lambda name=name: SimulatedRig(name, seed=1), settings, "compare")
        ch = change_pct(res)
        off = res["off"].metrics.mean["mean_force_n"]
        on = res["on"].metrics.mean["mean_force_n"]

        def pct(key: str, ch: dict[str, float | None] = ch) -> str:
            value = ch[key]
            return f"{value:+.1f}" if value is not None else "n/a"

        print(
            f"{name:<18}{'here':>6}{off:9.4f}{on:9.4f}{pct('mean_force_n'):>8}"
            f"{pct('rms_force_n'):>8}{pct('time_above_s'):>9}{pct('cycle_freq_hz'):>9}"
        )
        print(
            f"{'':<18}{'paper':>6}{paper.mean_force_off_n:9.4f}{paper.mean_force_on_n:9.4f}"
            f"{paper.mean_force_change_pct:+8.1f}{paper.rms_force_change_pct:+8.1f}"
            f"{'-39..-35':>9}{paper.cycle_freq_text():>14}"
        )


def main() -> int:
    for law in ("offset-free", "paper"):
        control_step_figures(law)
    simulation_figures()
    digital_twin()
    return 0


if __name__ == "__main__":
    sys.exit(main())
