"""One conformance test of the `Rig` interface, run against every rig body we have: the
simulated rig, SerialRig on the firmware emulator, and SerialRig on the real firmware binary
(hardware in the loop: the Mega 2560 .elf on simavr, tests/conftest.py)."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest

from hardware.firmware.host.emulator import EmulatorProcess
from hardware.rig import Rig

StartEmulator = Callable[..., EmulatorProcess]


@pytest.fixture(params=["simulated", "serial", "hil"])
def rig(request: pytest.FixtureRequest) -> Iterator[Rig]:
    if request.param == "simulated":
        from hardware.simulated.rig import SimulatedRig

        body: Rig = SimulatedRig("none", seed=0)
    else:
        from hardware.serial.rig import SerialRig

        start = "start_emulator" if request.param == "serial" else "start_hil"
        body = SerialRig(request.getfixturevalue(start)().port)
    yield body
    body.close()


def settle(rig: Rig, pressure_pa: np.ndarray | None, seconds: float, dt_s: float = 0.02) -> None:
    for _ in range(round(seconds / dt_s)):
        rig.read()
        if pressure_pa is not None:
            rig.command(pressure_pa)
        rig.advance(dt_s)


def test_is_a_rig_and_describes_itself(rig: Rig) -> None:
    assert isinstance(rig, Rig)
    info = rig.info
    assert info.kind in {"simulated", "serial"}
    assert info.n_bellows == 5


def test_declares_a_sensing_to_actuation_delay(rig: Rig) -> None:
    """A delay the controller can compensate: finite, non-negative, and for a line at least
    the time one SENSORS and one COMMAND frame take on the wire (63 B at 115200 baud)."""
    settle(rig, np.zeros(5), 0.2)
    delay = rig.declared_delay_s(1 / 18)
    assert np.isfinite(delay) and 0.0 <= delay < 1 / 18
    if rig.info.kind == "serial":
        assert delay >= 10 * 63 / 115200


def test_readings_have_plausible_shapes_types_and_units(rig: Rig) -> None:
    r = rig.read()
    for a in (r.disp_m, r.force_n):
        assert a.shape == (5,) and a.dtype == np.float64 and np.all(np.isfinite(a))
    assert np.all(np.abs(r.disp_m) < 5e-3)  # at rest, in metres: millimetres at most
    assert np.all(r.force_n >= 0) and np.all(r.force_n < 0.1)  # nothing touched, in newtons
    if r.pressure_pa is not None:
        assert r.pressure_pa.shape == (5,) and np.all(np.abs(r.pressure_pa) < 2e3)  # pascals
    t0 = r.t_s
    settle(rig, np.zeros(5), 0.1)
    assert rig.read().t_s > t0


def test_positive_pressure_moves_every_bellow_inward(rig: Rig) -> None:
    x0 = rig.read().disp_m
    settle(rig, np.full(5, 50e3), 1.0)
    r = rig.read()
    why = f"{r}, link: {getattr(rig, 'stats', None)}"  # a serial rig says what its line did
    assert np.all(r.disp_m - x0 > 10e-3), why  # model: about 21 mm at 50 kPa
    if r.pressure_pa is not None:
        assert np.allclose(r.pressure_pa, 50e3, rtol=0.05), why


def test_vent_brings_pressure_toward_zero(rig: Rig) -> None:
    settle(rig, np.full(5, 50e3), 0.6)
    before = rig.read()
    rig.vent()
    settle(rig, None, 0.6)
    after = rig.read()
    assert np.all(after.disp_m < 0.5 * before.disp_m)
    if after.pressure_pa is not None and before.pressure_pa is not None:
        assert np.all(np.abs(after.pressure_pa) < 0.1 * np.abs(before.pressure_pa))


def test_close_is_idempotent(rig: Rig) -> None:
    rig.close()
    rig.close()
