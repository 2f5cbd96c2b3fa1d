"""A NaN never leaves the worker: a rig whose force or pressure sensor starts answering NaN
(fault injected into a real SimulatedRig) makes the run fail, vented, naming the problem, and
every batch the worker sent is finite (so nothing non-finite can reach the database). A NaN
force or pressure is refused by the controller before it reaches an estimate or a command
(and the worker's own check of every sample would catch anything else)."""

from __future__ import annotations

import multiprocessing

import numpy as np
import pytest

from backend.runconfig.model import RunConfig
from backend.worker.channels import EstopChannel, GainsMailbox
from backend.worker.loop_state import WorkerRun
from backend.worker.messages import Ended, RunSpec, Samples, WorkerConfig
from backend.worker.process import Worker
from hardware.rig import Reading
from hardware.simulated.rig import SimulatedRig


class NanAfter(SimulatedRig):
    """The simulated rig, with one sensor failing to NaN after `good` readings."""

    def __init__(self, good: int, sensor: str) -> None:
        super().__init__("gelatin-round", seed=1)
        self.good = good
        self.sensor = sensor
        self.reads = 0
        self.vents = 0

    def read(self) -> Reading:
        reading = super().read()
        self.reads += 1
        if self.reads <= self.good:
            return reading
        nan = np.full(5, np.nan)
        if self.sensor == "force":
            return Reading(reading.t_s, reading.disp_m, nan, reading.pressure_pa)
        return Reading(reading.t_s, reading.disp_m, reading.force_n, nan)

    def vent(self) -> None:
        self.vents += 1
        super().vent()


@pytest.mark.parametrize(
    ("sensor", "said"),
    [("force", "force_n must be finite"), ("pressure", "pressure_pa must be finite")],
)
def test_a_nan_reading_fails_the_run_and_is_never_sent(sensor: str, said: str) -> None:
    ctx = multiprocessing.get_context("spawn")
    cmd_recv, _cmd_send = ctx.Pipe(duplex=False)
    out_recv, out_send = ctx.Pipe(duplex=False)
    estop = EstopChannel(ctx)
    worker = Worker(cmd_recv, out_send, WorkerConfig(), estop.worker_end, GainsMailbox(ctx))
    worker.estop.setup()
    rig = NanAfter(good=40, sensor=sensor)
    # without suspensions a faulty sensor fails the run (with them it holds it safe: see
    # test_service_suspensions.py)
    config = RunConfig(rate_hz=50.0, duration_s=10.0, realtime=False, suspension={"enabled": False})
    spec = RunSpec(1, config)
    worker.live = WorkerRun(spec, rig)
    while worker.live is not None:
        worker.step()
    messages = []
    while out_recv.poll(0):
        messages.append(out_recv.recv())
    batches = [m.batch for m in messages if isinstance(m, Samples)]
    (ended,) = [m for m in messages if isinstance(m, Ended)]
    assert ended.status == "failed" and said in ended.reason, ended.reason
    assert rig.vents >= 1
    sent = np.concatenate(batches)
    assert np.isfinite(sent).all() and sent.shape[0] == ended.steps
    assert 0 < ended.steps <= 41  # stopped at the first non-finite step
