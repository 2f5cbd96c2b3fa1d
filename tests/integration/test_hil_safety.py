"""Safety on the binary itself, read from the simulated pins: a silent host, set-points beyond
the limits, a sensor that stops answering or holds the bus, and a CPU that hangs.

The pins are read by the harness (--log-pins: one event per change, with the duty of a PWM
output from its timer's registers); "valves_vented" is every inflate and vacuum valve shut and
every exhaust open. All times are the AVR's simulated clock."""

from __future__ import annotations

import pytest
from hil_support import RawHost, StartHil, first_after, times

from hardware.firmware.host.hil import HilProcess
from hardware.serial.codec import (
    FLAG_VENTED,
    Command,
    Fault,
    FaultCode,
    Hello,
    HelloRequest,
    Sensors,
)

# Alone: simavr runs the .elf in step with wall time (a real-time harness); its
# pacing and the host's deadlines need the cores to themselves.
pytestmark = pytest.mark.alone


FRAME_S = 1 / 100  # the sketch's stream_hz
SWEEP_S = 0.003  # a sensor sweep takes 2.9 ms (test_hil_budget.py)
WIRE_TIMEOUT_S = 0.003  # Wire.setWireTimeout(3000) in the sketch
PLANT_STEP_S = 1 / 4000  # the harness samples the pins once a plant step
HALF = Command((5000,) * 5)  # 50 kPa on every bellow


def last_pins(hil: HilProcess, before_s: float = float("inf")) -> dict[tuple[str, int], dict]:
    """The newest pin event of each (valve, bellow) at or before `before_s`."""
    out = {}
    for f in hil.event_fields("pin"):
        if float(f["t_s"]) <= before_s:
            out[(f["valve"], int(f["bellow"]))] = f
    return out


def test_a_silent_host_vents_every_valve_within_250_ms_plus_a_frame(start_hil: StartHil) -> None:
    hil = start_hil("--log-pins")
    with RawHost(hil.port) as host:
        host.send(HelloRequest())
        host.pump(0.1)
        host.send(HALF)
        host.pump(0.7)  # then nothing: no COMMAND, no HEARTBEAT
    command_s = times(hil, "host_frame", type="COMMAND")[-1]
    vent_s = first_after(times(hil, "valves_vented"), command_s)
    driven = last_pins(hil, vent_s - 0.05)  # (vent_all() may straddle two pin samples)
    assert all(float(driven[("inflate", i)]["duty"]) > 0.3 for i in range(5)), driven
    assert all(driven[("exhaust", i)]["duty"] == "0.000000" for i in range(5))
    # The core vents once 250 ms have passed, checked every loop() pass.
    assert 0.250 <= vent_s - command_s <= 0.250 + FRAME_S + PLANT_STEP_S
    vented = last_pins(hil)
    for i in range(5):
        assert vented[("inflate", i)]["duty"] == vented[("vacuum", i)]["duty"] == "0.000000"
        assert vented[("exhaust", i)]["duty"] == "1.000000"
    faults = host.of_type(Fault)
    assert [f.code for f in faults] == [FaultCode.WATCHDOG]
    assert 250 <= faults[0].value <= 250 + 1000 * FRAME_S


def test_set_points_beyond_the_limits_are_clamped_at_the_pins(start_hil: StartHil) -> None:
    """The firmware clamps to -80..150 kPa: far beyond the top is the top (inflate fully on,
    as the limit itself), just beyond the bottom the bottom; what is inside maps to its duty
    (p / limit of the 4000 steps of valve_pins.h, fast PWM: OCR + 1 of TOP + 1). The first
    clamped bellow is reported with what was asked."""
    hil = start_hil("--log-pins")
    with RawHost(hil.port) as host:
        host.send(HelloRequest())
        host.pump(0.1)
        host.send(Command((30000, -8001, 7500, 15000, -4000)))
        host.pump(0.1)
    pins = last_pins(hil)
    assert pins[("inflate", 0)]["duty"] == "1.000000"  # 300 kPa asked: 150 kPa
    assert pins[("vacuum", 1)]["duty"] == "1.000000"  # -80.01 kPa asked: -80 kPa
    assert pins[("inflate", 2)]["ocr"] == "1999"  # 75 kPa: 2000 steps
    assert float(pins[("inflate", 2)]["duty"]) == pytest.approx(0.5)
    assert pins[("inflate", 3)]["duty"] == "1.000000"  # exactly the limit: not clamped
    assert pins[("vacuum", 4)]["ocr"] == "1999"  # -40 kPa: 2000 steps
    assert float(pins[("vacuum", 4)]["duty"]) == pytest.approx(0.5)
    for i, other in ((0, "vacuum"), (1, "inflate"), (2, "vacuum"), (3, "vacuum"), (4, "inflate")):
        assert pins[(other, i)]["duty"] == "0.000000"
        assert pins[("exhaust", i)]["duty"] == "0.000000"
    faults = host.of_type(Fault)
    assert [(f.code, f.bellow, f.value) for f in faults] == [(FaultCode.PRESSURE_CLAMPED, 0, 30000)]


def driven_spells(hil: HilProcess, t0: float, t1: float = float("inf")) -> list[float]:
    """How long each spell of driven valves that began between t0 and t1 lasted."""
    vented = times(hil, "valves_vented")
    return [first_after(vented, d) - d for d in times(hil, "valves_driven") if t0 < d < t1]


def test_a_sensor_that_stops_answering_vents_within_one_sweep(start_hil: StartHil) -> None:
    """The ADS1115 of bellow 2 no longer acknowledges its address 0.3 s after HELLO. The next
    sweep fails there: FAULT(SENSOR, bellow 2) and a vent; the host here ignores the fault and
    keeps commanding, and each failed sweep vents again. The firmware loop never stalls."""
    hil = start_hil("--log-pins", "--sensor-fault", "force:2:nack:0.3")
    with RawHost(hil.port) as host:
        host.send(HelloRequest())
        host.pump(0.8, every_s=0.02, msg=HALF)
        host.send(HelloRequest())  # still answered: the loop and the bus are alive
        host.pump(0.1)
    fault_s = times(hil, "sensor_fault_begin")[0]
    assert fault_s > first_after(times(hil, "valves_driven"), 0.0)  # it was driving then
    assert first_after(times(hil, "valves_vented"), fault_s) - fault_s <= FRAME_S + SWEEP_S
    sensor_faults = [f for f in host.of_type(Fault) if f.code == FaultCode.SENSOR]
    assert [f.bellow for f in sensor_faults] == [2]  # once, naming the bellow
    spells = driven_spells(hil, fault_s)
    assert len(spells) >= 10 and max(spells) <= FRAME_S + SWEEP_S, spells
    assert len(host.of_type(Hello)) == 2
    assert not hil.event_fields("avr_reset") and not hil.event_fields("twi_start_stalled")


def test_a_sensor_holding_sda_low_vents_and_the_bus_recovers(start_hil: StartHil) -> None:
    """The VCNL4040 of bellow 3 holds SDA low for 0.6 s. Once the mux routes channel 3, no START
    completes: Wire's 3 ms timeout fails the read (FAULT(SENSOR, bellow 3), vent) and resets the
    TWI; the loop goes on (HELLO answered mid-fault, no watchdog reset). The mux stays on
    channel 3, so the whole bus is down until the part lets go; then SENSORS resume."""
    hil = start_hil("--log-pins", "--sensor-fault", "prox:3:sda-low:0.3:0.6")
    with RawHost(hil.port) as host:
        host.send(HelloRequest())
        host.pump(0.6, every_s=0.02, msg=HALF)
        host.send(HelloRequest())  # mid-fault
        host.pump(0.9, every_s=0.02, msg=HALF)
    begin_s, end_s = times(hil, "sensor_fault_begin")[0], times(hil, "sensor_fault_end")[0]
    vent_s = first_after(times(hil, "valves_vented"), begin_s)
    assert vent_s - begin_s <= FRAME_S + SWEEP_S + WIRE_TIMEOUT_S
    assert hil.event_fields("twi_start_stalled")
    sensor_faults = [f for f in host.of_type(Fault) if f.code == FaultCode.SENSOR]
    assert sensor_faults and sensor_faults[0].bellow == 3
    hellos = times(hil, "device_hello")
    assert len(hellos) == 2 and begin_s < hellos[1] < end_s
    assert not hil.event_fields("avr_reset")
    spells = driven_spells(hil, begin_s, end_s - FRAME_S - SWEEP_S)
    assert spells and max(spells) <= FRAME_S + SWEEP_S + WIRE_TIMEOUT_S, spells
    # Recovered: SENSORS again after the mid-fault HELLO, and a COMMAND holds the valves.
    messages = [m for _, m in host.frames]
    second_hello = [i for i, m in enumerate(messages) if isinstance(m, Hello)][1]
    assert any(isinstance(m, Sensors) for m in messages[second_hello:])
    driven_s, vented_s = times(hil, "valves_driven"), times(hil, "valves_vented")
    assert max(driven_s) > max(vented_s)  # it ends driven: no failed sweep after the release
    assert max(vented_s) < end_s + FRAME_S + SWEEP_S + WIRE_TIMEOUT_S


def test_the_hardware_watchdog_resets_a_hung_cpu_into_the_vented_state(
    start_hil: StartHil,
) -> None:
    """0.3 s after HELLO the CPU hangs with interrupts off while inflating; the host is alive
    and commanding, and the firmware's own 250 ms watchdog runs in the hung loop. Only the AVR's
    watchdog (120 ms nominal; 16K cycles of its 128 kHz oscillator) gets the valves vented: it
    resets the AVR, and .init3 vents before the C runtime. The board then boots as new."""
    hil = start_hil("--log-pins", "--hang-after-s", "0.3")
    with RawHost(hil.port) as host:
        host.send(HelloRequest())
        host.pump(0.8, every_s=0.02, msg=HALF)
        host.send(HelloRequest())
        host.pump(0.1)
    hang_s = times(hil, "hang_injected")[0]
    (reset,) = hil.event_fields("avr_reset")
    reset_s = float(reset["t_s"])
    assert reset["cause"] == "watchdog"
    vented = times(hil, "valves_vented")
    assert max(times(hil, "valves_driven")) < hang_s  # driven when it hung ...
    assert not [t for t in vented if hang_s < t < reset_s]  # ... and stayed driven
    assert 0.100 <= reset_s - hang_s <= 0.140
    # .init3 runs some hundred cycles after the reset vector; the pins are sampled each step.
    assert first_after(vented, reset_s) - reset_s <= 0.001
    assert len(times(hil, "device_hello")) == 2  # rebooted and answering


def test_a_force_above_the_firmware_limit_vents_on_its_own(start_hil: StartHil) -> None:
    """Bellow 2 presses on a stiff spring (5000 N/m from 2 mm) at 150 kPa: about 4.8 N, beyond
    the 4.096 N the ADS1115 reports at this calibration before it saturates. The board's limit
    (4 N, under that full scale) trips: FAULT(FORCE_LIMIT, bellow 2) and a vent, with no help
    from the host, which here keeps commanding and gets each COMMAND vented at the next sample.
    (With the core's 6 N default the reading stopped at 4.096 N and nothing tripped.)"""
    hil = start_hil("--log-pins", "--contact-at-mm", "2", "--contact-stiffness-n-per-m", "5000")
    with RawHost(hil.port) as host:
        host.send(HelloRequest())
        host.pump(1.0, every_s=0.02, msg=Command((0, 0, 15000, 0, 0)))
    faults = [f for f in host.of_type(Fault) if f.code == FaultCode.FORCE_LIMIT]
    assert faults and {f.bellow for f in faults} == {2}
    assert 32000 < faults[0].value <= 32767  # raw counts: above 4 N, at most the full scale
    # Every reading above the limit was already vented when it was sent (the check comes
    # first); once vented the force falls, and the next COMMAND may press again.
    over = [m for m in host.of_type(Sensors) if m.force_counts[2] > 32000]
    assert over and all(m.flags & FLAG_VENTED for m in over)
    assert len(times(hil, "valves_vented")) > 2  # the boot vent, then one per excursion at least
