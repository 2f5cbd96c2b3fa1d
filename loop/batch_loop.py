"""The closed loop of many simulated runs at once: a study's points in one batched call.

Every point is a (LoopSettings, SimulatedRig) pair as a single run takes them
(`loop.closed_loop.run_closed_loop`). The batch runs one controller over all 5N bellows
(each point's own model and start lags), one admittance bank (each point's own gains), the
points' raised-cosine waves evaluated together and one `BatchRig`, so the per-step cost of
numpy calls is shared by every point while each point computes what it would alone (the tests
hold a batched point to its single run to 1e-9).

Points of one batch must share what the controller is built from: rate, duration, law, weights,
velocity filter, assumed delay and the rig's sensor delay and pressure sensing. `batch_key` says
which points can share a batch. A point whose force passes its limit is aborted as a single run
would be (its recording ends at the step before, its rig is vented) and the others go on.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from controller.laws.admittance_bank import AdmittanceBank
from controller.laws.reference import ReferencePoint
from controller.laws.tracking import make_controller
from controller.motion.trajectory import Trajectory
from hardware.rig import N_BELLOWS
from hardware.simulated.batch import BatchRig
from hardware.simulated.rig import SimulatedRig
from loop.closed_loop import SAMPLE_FIELDS, LoopSettings, Recording

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BatchResult:
    """One point: its recording (all steps, or up to an abort) and why it ended early, if so."""

    recording: Recording
    aborted: str = ""


def batch_key(settings: LoopSettings, rig: SimulatedRig) -> tuple[object, ...]:
    """Points with equal keys can run in one batch."""
    w = settings.weights
    o = rig.options
    return (
        settings.rate_hz,
        settings.n_steps,
        settings.law,
        w.Q.tobytes(),
        w.R.tobytes(),
        w.terminal.tobytes(),
        w.horizon,
        w.receding_horizon_s,
        w.terminal_pressure_weight,
        settings.velocity_filter_s,
        settings.assumed_delay_s,
        settings.bellow,
        o.substep_s,
        o.delay_steps,
        o.measure_pressure,
        o.effects_on,
    )


class _Waves:
    """The points' raised cosines, x_d = ½A(1 − cos θ), θ = 2π f t − φ, per bellow."""

    def __init__(self, waves: list[Trajectory]) -> None:
        self.half = np.concatenate([0.5 * w.amplitudes_m for w in waves])
        self.omega = np.repeat([2 * np.pi * w.frequency_hz for w in waves], N_BELLOWS)
        self.phase = np.concatenate([np.asarray(w.phase_rad, dtype=float) for w in waves])

    def at(self, t_s: float) -> ReferencePoint:
        theta = self.omega * t_s - self.phase
        running = theta > 0.0
        c = np.cos(theta)
        x = np.where(running, self.half * (1.0 - c), 0.0)
        v = np.where(running, self.half * self.omega * np.sin(theta), 0.0)
        a = np.where(running, self.half * self.omega**2 * c, 0.0)
        return ReferencePoint(x, v, a)


def run_batch(points: list[tuple[LoopSettings, SimulatedRig]]) -> list[BatchResult]:
    """Run every point to its end; points must share one `batch_key`.

    The batch twin of `loop.closed_loop.ClosedLoop`: one controller over all 5N bellows, an
    AdmittanceBank and a BatchRig, where the single run has a law per run, an
    AdmittanceFilter and a SimulatedRig. It does not replace the single run, which is the live
    loop (any rig, live changes, a sample per step; ClosedLoop's docstring). One test holds
    them equal, bit for bit:
    tests/unit/loop/test_batch_loop.py::test_batched_points_equal_their_single_runs_bit_for_bit.
    """
    keys = {batch_key(s, r) for s, r in points}
    if len(keys) != 1:
        raise ValueError("the points of a batch must share their batch_key (see batch_key)")
    settings = [s for s, _ in points]
    first = settings[0]
    for s in settings:
        if not isinstance(s.trajectory, Trajectory):
            raise ValueError("a batch runs raised-cosine trajectories only")
    rig = BatchRig([r for _, r in points])
    n_points = len(points)
    models = None
    if any(s.model is not None for s in settings):
        models = tuple(m for s in settings for m in (s.model or (s.bellow,) * N_BELLOWS))
    start = tuple(t for s in settings for t in s.trajectory.start_s)
    measured = rig.read().pressure_pa is not None
    config = first.controller_config(measured, rig.declared_delay_s(first.dt_s))
    config = replace(config, n_bellows=rig.n, model=models, start_s=start)
    controller = make_controller(config)
    bank = AdmittanceBank(
        [s.gains for s in settings], [s.admittance_enabled for s in settings], first.dt_s
    )
    waves = _Waves([s.trajectory for s in settings])  # type: ignore[misc]
    limits = np.repeat([s.force_limit_n for s in settings], N_BELLOWS)
    n_steps, dt = first.n_steps, first.dt_s
    record = {name: np.empty((n_steps, rig.n)) for name in SAMPLE_FIELDS}
    ended = np.full(n_points, n_steps)
    reasons = [""] * n_points
    for k in range(n_steps):
        t = k * dt
        reading = rig.read()
        over = (reading.force_n > limits).reshape(n_points, N_BELLOWS)
        newly = over.any(axis=1) & (ended == n_steps)
        if newly.any():
            for p in (int(i) for i in np.flatnonzero(newly)):
                b = int(np.argmax(reading.force_n[N_BELLOWS * p : N_BELLOWS * (p + 1)]))
                f = reading.force_n[N_BELLOWS * p + b]
                reasons[p] = (
                    f"bellow {b} force {f:.3f} N is above the safety limit "
                    f"{settings[p].force_limit_n:.3f} N; the rig has been vented"
                )
                ended[p] = k
            rig.vent(newly)
        bank.advance(reading.force_n)
        desired = waves.at(t)
        ref_now = desired.shifted(bank.offsets())
        ref_next = waves.at(t + dt).shifted(bank.offsets_next())
        u = controller.step(
            k, reading.disp_m, reading.force_n, ref_now, ref_next, reading.pressure_pa
        )
        u = np.where(np.repeat(ended < n_steps, N_BELLOWS), 0.0, u)
        rig.command(u)
        rig.advance(dt)
        pressure = reading.pressure_pa if reading.pressure_pa is not None else controller.p_hat
        row = (
            desired.disp_m,
            ref_now.disp_m,
            reading.disp_m,
            controller.v_hat,
            reading.force_n,
            u,
            pressure,
        )
        for name, value in zip(SAMPLE_FIELDS, row, strict=True):
            record[name][k] = value
    t_s = np.arange(n_steps, dtype=np.float64) * dt
    results = []
    for j in range(n_points):
        cols = slice(N_BELLOWS * j, N_BELLOWS * (j + 1))
        steps = int(ended[j])
        fields = {name: record[name][:steps, cols].copy() for name in SAMPLE_FIELDS}
        results.append(BatchResult(Recording(t_s[:steps].copy(), fields), reasons[j]))
    return results
