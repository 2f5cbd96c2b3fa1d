"""Closed loop on the simulated rig with the defaults: the paper's method end to end."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from controller.model.params import BellowParams
from hardware.errors import SafetyLimitError
from hardware.simulated.rig import SimulatedRig, SimulationOptions
from loop.closed_loop import LoopSettings, run_closed_loop
from loop.experiment import run_experiment


@pytest.fixture(scope="module")
def free_space_run():
    rig = SimulatedRig("none", seed=3)
    return run_closed_loop(rig, LoopSettings(rate_hz=18.0, duration_s=30.0))


def test_free_space_tracking_at_18_hz(free_space_run):
    rec = free_space_run
    keep = rec.t_s >= 10.0  # after the first cycle
    error = rec["disp_m"][keep] - rec["ref_m"][keep]
    assert np.sqrt(np.mean(error**2)) <= 1.5e-3
    assert np.abs(error).max() <= 3e-3
    assert len(rec) == 30 * 18


def test_pressures_stay_inside_the_limits(free_space_run):
    b = BellowParams()
    u = free_space_run["pressure_cmd_pa"]
    assert u.max() <= b.pressure_max_pa and u.min() >= b.pressure_min_pa
    assert np.all(np.isfinite(free_space_run["disp_m"]))


def test_centred_round_object_gives_five_identical_channels():
    rig = SimulatedRig("gelatin-round", options=SimulationOptions().ideal())
    rec = run_closed_loop(rig, LoopSettings(rate_hz=18.0, duration_s=20.0))
    for name in ("disp_m", "force_n", "pressure_cmd_pa", "admit_ref_m"):
        spread = np.ptp(rec[name], axis=1).max()
        assert spread <= 1e-12 * max(1.0, np.abs(rec[name]).max()), name
    assert rec["force_n"].max() > 0.1  # it did touch the object


def test_admittance_lowers_the_gelatin_force():
    results = run_experiment(
        lambda: SimulatedRig("gelatin-round", seed=1),
        LoopSettings(rate_hz=18.0, duration_s=30.0),
        "compare",
    )
    off, on = results["off"].metrics.mean, results["on"].metrics.mean
    assert on["mean_force_n"] < 0.9 * off["mean_force_n"]
    assert results["off"].metrics.force_threshold_n == results["on"].metrics.force_threshold_n


def test_force_above_the_limit_aborts_and_vents():
    rig = SimulatedRig("gelatin-round", seed=1)
    with pytest.raises(SafetyLimitError, match=r"bellow \d force .* above the safety limit") as err:
        run_closed_loop(rig, LoopSettings(duration_s=30.0, force_limit_n=0.3))
    assert err.value.bellow is not None
    assert np.all(rig.pressure_pa == 0.0)


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "backend.cli.main", "simulate", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_cli_json_compare(tmp_path):
    csv_path = tmp_path / "samples.csv"
    out = run_cli(
        "--object",
        "gelatin-irregular",
        "--admittance",
        "compare",
        "--duration-s",
        "20",
        "--json",
        "--csv",
        str(csv_path),
    )
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert set(data) >= {"off", "on", "change_pct", "config"}
    for key in (
        "mean_force_n",
        "rms_force_n",
        "peak_force_n",
        "time_above_s",
        "cycle_freq_hz",
        "tracking_rms_m",
        "config",
    ):
        assert key in data["off"] and key in data["on"]
    change = data["change_pct"]["mean_force_n"]
    expected = 100 * (data["on"]["mean_force_n"] / data["off"]["mean_force_n"] - 1)
    assert change == pytest.approx(expected)
    assert data["config"]["trajectory"]["amplitude_m"] == pytest.approx(20.8e-3)
    assert data["off"]["config"]["admittance"]["enabled"] is False
    lines = csv_path.read_text().splitlines()
    assert len(lines) == 1 + 2 * 20 * 18
    # The service's export columns after `run`, every float given back exactly.
    from backend.storage.exports import COLUMNS

    rows = list(csv.reader(lines))
    assert rows[0] == ["run", *COLUMNS]
    assert rows[1][:3] == ["off", "0", "0"] and len(rows[1]) == 1 + len(COLUMNS)
    assert float(rows[2][2]) == 1 / 18 and rows[-1][0] == "on"
    assert "progress" not in out.stderr and "[#" not in out.stderr


def test_cli_table_and_custom_trajectory():
    out = run_cli(
        "--object",
        "none",
        "--admittance",
        "off",
        "--duration-s",
        "12",
        "--mode",
        "custom",
        "--amplitude-mm",
        "10",
        "--frequency-hz",
        "0.2",
    )
    assert out.returncode == 0, out.stderr
    assert "mean force" in out.stdout and "tracking RMS" in out.stdout


def test_cli_refuses_bad_values_with_a_message():
    out = run_cli("--duration-s", "-3", "--json")
    assert out.returncode == 2
    assert "duration_s" in out.stderr and "Traceback" not in out.stderr


def test_a_run_too_short_for_metrics_still_reports_what_it_ran():
    """10 s of a 0.1 Hz wave keeps no full cycle after the first: the metrics are null with
    the reason, and what is known (samples, rate, frames) is printed; exit status 0."""
    out = run_cli("--duration-s", "10", "--rate-hz", "18", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    for label in ("off", "on"):
        assert data[label]["mean_force_n"] is None and data[label]["tracking_rms_m"] is None
        assert "less than one full cycle" in data[label]["metrics_unavailable"]
        assert data[label]["samples"] == 180 and data[label]["achieved_rate_hz"] > 0
    assert data["change_pct"]["mean_force_n"] is None
    table = run_cli("--duration-s", "10", "--rate-hz", "18")
    assert table.returncode == 0 and "no metrics: metrics cannot be computed" in table.stdout


@pytest.mark.parametrize("at_s", [3.0, 7.0, 14.0])
def test_live_trajectory_switch_continues_without_a_jump(at_s):
    """Rising (3 s), falling (7 s) and above the new stroke (14 s: 18.8 mm > 16 mm, rising):
    bellow 0 continues on the new wave's phase; what is left is blended out, never stepped."""
    from controller.motion.trajectory import postprandial
    from loop.closed_loop import ClosedLoop

    settings = LoopSettings(rate_hz=18.0, duration_s=60.0)
    loop = ClosedLoop(SimulatedRig("none", seed=2), settings)
    samples = [loop.step() for _ in range(int(at_s * 18))]
    loop.set_trajectory(postprandial())
    samples += [loop.step() for _ in range(40 * 18)]
    ref = np.array([s.ref_m[0] for s in samples])
    k = int(at_s * 18)
    new = postprandial()
    own_step = new.max_speed_m_s / 18.0
    old_step = settings.trajectory.max_speed_m_s / 18.0
    steps = np.abs(np.diff(ref[k - 3 :]))
    assert steps[:3].max() <= old_step  # before the switch: the old wave
    assert steps[3:].max() <= 1.5 * max(own_step, old_step)
    t = np.array([s.t_s for s in samples[k:]])
    expected, _ = new.reference(t - loop.trajectory_origin_s)
    if at_s < 10:  # inside the new stroke: the new wave itself, in the same direction
        np.testing.assert_allclose(ref[k:], expected[:, 0], atol=1e-15)
        assert np.sign(ref[k + 1] - ref[k]) == np.sign(ref[k - 1] - ref[k - 2])
    else:  # above it: the new wave from its peak, with the excess blended out over time
        assert abs(ref[k] - ref[k - 1]) <= old_step
        assert expected[0, 0] == pytest.approx(new.amplitude_m)
        np.testing.assert_allclose(ref[-18:], expected[-18:, 0], atol=1e-15)
