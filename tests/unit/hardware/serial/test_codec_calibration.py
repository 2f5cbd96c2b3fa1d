"""Counts <-> SI conversion: exact round trips, half-count accuracy, clamps, files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.serial.calibration import INT16_MAX, INT16_MIN, CountsCalibration
from hardware.serial.codec import Hello, decode_message, encode_message

N = 5
scale = st.floats(1e-7, 1e3).flatmap(lambda v: st.sampled_from([v, -v]))
offset = st.integers(-1000, 1000)


@st.composite
def calibrations(draw: st.DrawFn) -> CountsCalibration:
    vec = lambda e: tuple(draw(st.lists(e, min_size=N, max_size=N)))  # noqa: E731
    return CountsCalibration(vec(scale), vec(offset), vec(scale), vec(offset), vec(scale),
                             vec(offset), draw(st.floats(0.01, 1000)))  # fmt: skip


counts5 = st.lists(st.integers(INT16_MIN + 1000, INT16_MAX - 1000), min_size=N, max_size=N)


@given(calibrations(), counts5)
def test_counts_to_si_to_counts_is_exact(cal: CountsCalibration, counts: list[int]) -> None:
    c = np.array(counts)
    assert np.array_equal(cal.disp_counts(cal.disp_m(c)), c)
    assert np.array_equal(cal.force_counts(cal.force_n(c)), c)
    assert np.array_equal(cal.pressure_counts(cal.pressure_pa(c)), c)


@given(calibrations(), st.lists(st.floats(-1, 1), min_size=N, max_size=N))
def test_si_to_counts_to_si_is_within_half_a_count(
    cal: CountsCalibration, frac: list[float]
) -> None:
    # Values spanning +-20000 counts of each bellow's own scale, so none saturates.
    per = np.array(cal.force_n_per_count)
    force = np.array(frac) * 20000 * np.abs(per)
    back = cal.force_n(cal.force_counts(force))
    assert np.all(np.abs(back - force) <= 0.5 * np.abs(per) * (1 + 1e-9))


def test_conversion_is_per_bellow() -> None:
    cal = CountsCalibration(
        disp_m_per_count=(1e-6, 2e-6, 1e-6, 1e-6, -1e-6),
        disp_offset_counts=(0, 0, 100, 0, 0),
        force_n_per_count=(1e-3,) * 5,
        force_offset_counts=(0, 10, 0, 0, 0),
        pressure_pa_per_count=(10.0,) * 5,
        pressure_offset_counts=(0,) * 5,
        command_pa_per_count=10.0,
    )
    assert np.allclose(cal.disp_m([1000] * 5), [1e-3, 2e-3, 0.9e-3, 1e-3, -1e-3])
    assert np.allclose(cal.force_n([10] * 5), [0.01, 0.0, 0.01, 0.01, 0.01])
    assert cal.force_n_of(1, 1010) == pytest.approx(1.0)


@given(st.lists(st.floats(-1e6, 1e6), min_size=N, max_size=N), st.floats(0.5, 50))
def test_command_counts_never_cross_the_limits(p: list[float], s: float) -> None:
    cal = CountsCalibration.uniform(N, command_pa_per_count=s)
    counts = cal.command_counts(p, -80e3, 150e3)
    pa = cal.command_pa(counts)
    assert np.all(pa >= -80e3) and np.all(pa <= 150e3)
    inside = (np.array(p) > -80e3) & (np.array(p) < 150e3) & (np.abs(p) / s < INT16_MAX)
    assert np.all(np.abs(pa - np.array(p))[inside] <= s / 2 + 1e-9)


def test_command_counts_saturate_at_int16() -> None:
    cal = CountsCalibration.uniform(2, command_pa_per_count=1.0)
    assert list(cal.command_counts([1e9, -1e9])) == [INT16_MAX, INT16_MIN]


def test_file_round_trip(tmp_path: Path) -> None:
    cal = CountsCalibration(
        (1e-6, 1.1e-6),
        (1, 2),
        (2e-4, 3e-4),
        (3, 4),
        (10.0, 11.0),
        (5, 6),
        command_pa_per_count=10.0,
    )
    path = tmp_path / "cal.json"
    cal.to_file(path)
    assert CountsCalibration.from_file(path) == cal


def test_from_dict_spreads_scalars_over_bellows(tmp_path: Path) -> None:
    data = {
        "n_bellows": 5, "disp_m_per_count": 1e-6, "disp_offset_counts": 0,
        "force_n_per_count": 2e-4, "force_offset_counts": [1, 2, 3, 4, 5],
        "pressure_pa_per_count": 10, "pressure_offset_counts": 0, "command_pa_per_count": 10,
    }  # fmt: skip
    path = tmp_path / "cal.json"
    path.write_text(json.dumps(data))
    cal = CountsCalibration.from_file(path)
    assert cal.n_bellows == 5 and cal.force_offset_counts == (1, 2, 3, 4, 5)
    assert cal.disp_m_per_count == (1e-6,) * 5


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"force_n_per_count": (2e-4, 0.0)}, r"force_n_per_count\[1\]"),
        ({"disp_m_per_count": (float("nan"), 1e-6)}, r"disp_m_per_count\[0\]"),
        ({"pressure_offset_counts": (0, 40000)}, r"pressure_offset_counts\[1\]"),
        ({"force_offset_counts": (0,)}, "force_offset_counts"),
        ({"command_pa_per_count": -1.0}, "command_pa_per_count"),
    ],
)
def test_invalid_calibrations_name_the_field(change: dict[str, object], field: str) -> None:
    good = CountsCalibration.uniform(2).to_dict()
    good.update({k: list(v) if isinstance(v, tuple) else v for k, v in change.items()})
    with pytest.raises(ValueError, match=field):
        CountsCalibration.from_dict(good)


def test_missing_fields_and_bad_files_are_value_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="missing"):
        CountsCalibration.from_dict({"disp_m_per_count": 1.0})
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match=r"bad\.json"):
        CountsCalibration.from_file(bad)


@given(calibrations())
def test_hello_carries_the_calibration_to_float32(cal: CountsCalibration) -> None:
    hello = Hello((1, 2, 3), 1, N, True, 200, 250, -80000, 150000, cal)
    _, back = decode_message(encode_message(hello, 0)[:-1])
    assert isinstance(back, Hello)
    got = back.calibration
    assert got.disp_offset_counts == cal.disp_offset_counts
    assert np.allclose(got.force_n_per_count, cal.force_n_per_count, rtol=1e-7, atol=0)
    assert np.allclose(got.command_pa_per_count, cal.command_pa_per_count, rtol=1e-7)
