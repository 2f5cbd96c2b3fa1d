"""The block codec: a reading on a sensor's grid comes back as its decimal value (within an ulp of
the rig's float), the loop's clock bit for bit, any other finite value within its signal's
stated tolerance, non-finite and huge values exactly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from backend.storage.codec import BlobError, as_sealed, decode_signal, encode_plain, encode_signal
from backend.storage.layout import PRECISION, SIGNALS, quantum

finite = st.floats(-1e7, 1e7, allow_nan=False, allow_infinity=False)
blocks = st.integers(1, 300).flatmap(lambda n: arrays(np.float64, (n, 5), elements=finite))


def round_trip(values: np.ndarray, start: int, name: str) -> np.ndarray:
    blob, stored = encode_signal(values, start, PRECISION[name])
    back = decode_signal(blob, start)
    assert back.shape == values.shape
    # what the writer keeps as "stored" is exactly what a reader decodes
    np.testing.assert_array_equal(back.view(np.int64), np.asarray(stored).view(np.int64))
    return back


@settings(max_examples=60, deadline=None)
@given(values=blocks, name=st.sampled_from(SIGNALS[1:]), start=st.integers(0, 10**7))
def test_any_finite_value_comes_back_within_its_signals_tolerance(
    values: np.ndarray, name: str, start: int
) -> None:
    back = round_trip(values, start, name)
    # half the grid, plus the float rounding of k · q itself
    bound = PRECISION[name].tolerance + np.abs(values) * 2.0**-52
    assert (np.abs(back - values) <= bound).all()


@pytest.mark.parametrize(
    ("name", "lsb"),
    [
        ("disp_m", 10e-6),
        ("disp_m", 1e-6),
        ("force_n", 1e-3),
        ("force_n", 1e-4),
        ("pressure_pa", 100.0),
        ("pressure_pa", 10.0),
        ("pressure_cmd_pa", 10.0),
    ],
)
def test_a_reading_on_a_sensor_grid_comes_back_as_its_decimal_value(name: str, lsb: float) -> None:
    rng = np.random.default_rng(3)
    raw = np.cumsum(rng.normal(0, 5 * lsb, (1024, 5)), axis=0) + rng.normal(0, 2 * lsb, (1024, 5))
    counts = np.round(raw / lsb)
    quantised = counts * lsb  # how the simulated rig quantises its readings
    back = round_trip(quantised, 7, name)
    assert (np.abs(back - quantised) <= np.spacing(np.abs(quantised))).all()
    decimal = counts / round(1 / lsb) if lsb < 1 else counts * lsb
    np.testing.assert_array_equal(back, decimal)  # the float nearest the decimal reading
    text = [repr(float(v)) for v in back[:50, 0]]
    assert max(len(t) for t in text) <= 12, text  # short decimals, not 0.30000000000000004
    np.testing.assert_array_equal([float(t) for t in text], back[:50, 0])


@pytest.mark.parametrize("rate_hz", [18.0, 100.0, 50.0, 1000.0, 7.3])
@pytest.mark.parametrize("start", [0, 1, 1023, 1_440_000])
def test_the_loops_clock_comes_back_bit_for_bit_and_costs_nothing(
    rate_hz: float, start: int
) -> None:
    dt = 1.0 / rate_hz
    t = (np.arange(start, start + 700) * dt).reshape(-1, 1)  # t_s = steps_done * dt_s
    blob, _ = encode_signal(t, start, PRECISION["t_s"])
    np.testing.assert_array_equal(decode_signal(blob, start), t)
    assert len(blob) < 64


def test_a_wall_clock_time_is_kept_to_half_a_nanosecond() -> None:
    t = (1000.0 + np.cumsum(np.random.default_rng(1).uniform(0.009, 0.011, 500))).reshape(-1, 1)
    back = round_trip(t, 0, "t_s")
    assert np.abs(back - t).max() <= 0.5e-9


def test_non_finite_and_huge_values_are_kept_exactly() -> None:
    values = np.zeros((20, 5))
    values[3, 0] = np.nan
    values[4, 1] = np.inf
    values[5, 2] = -np.inf
    values[:, 3] = 1e300
    values[:, 4] = np.linspace(-1, 1, 20)
    back = round_trip(values, 0, "force_n")
    np.testing.assert_array_equal(back[:, :4].view(np.int64), values[:, :4].view(np.int64))
    assert np.abs(back[:, 4] - values[:, 4]).max() <= PRECISION["force_n"].tolerance


def test_one_and_two_step_blocks() -> None:
    for n in (1, 2, 3):
        values = np.arange(n * 5, dtype=float).reshape(n, 5) / 1000
        np.testing.assert_array_equal(round_trip(values, 5, "force_n"), values)


def test_a_smooth_reference_and_a_quiet_sensor_pack_into_a_few_bits() -> None:
    t = np.arange(1024) * 0.01
    ref = (0.008 * (1 - np.cos(2 * np.pi * 0.05 * t)))[:, None] * np.ones((1, 5))
    blob, _ = encode_signal(ref, 0, PRECISION["ref_m"])
    assert len(blob) < 1024 * 5 * 1.0  # < 1 byte per value at 1 nm (8 as float64)
    idle = np.zeros((1024, 5))
    blob, _ = encode_signal(idle, 0, PRECISION["force_n"])
    assert len(blob) < 200


in_range = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    values=st.integers(2, 300).flatmap(lambda n: arrays(np.float64, (n, 5), elements=in_range)),
    on_grid=st.lists(st.booleans(), min_size=5, max_size=5),
    name=st.sampled_from(SIGNALS[1:]),
    cut=st.floats(0, 1),
)
def test_an_open_rows_values_are_its_sealed_blocks_whatever_the_rows(
    values: np.ndarray, on_grid: list[bool], name: str, cut: float
) -> None:
    """as_sealed over any part of a block gives that part of what the sealed block decodes to:
    a column's grid may differ (a row of readings on the sensor's grid, a block with values
    off it), the value kept does not."""
    exact = PRECISION[name].exact_exponents
    lsb = quantum(exact[-1] if exact else PRECISION[name].floor_exponent + 2)
    for j, grid in enumerate(on_grid):  # some columns as a sensor gives them: k × lsb
        if grid:
            values[:, j] = np.rint(values[:, j] / lsb) * lsb
    start = 1000
    sealed = decode_signal(encode_signal(values, start, PRECISION[name])[0], start)
    at = max(1, min(len(values) - 1, round(cut * len(values))))
    head, _ = as_sealed(values[:at], start, PRECISION[name])
    tail, _ = as_sealed(values[at:], start + at, PRECISION[name])
    np.testing.assert_array_equal(np.concatenate([head, tail]), sealed)


def test_plain_blobs_keep_every_float_as_it_came() -> None:
    values = np.random.default_rng(2).normal(size=(37, 5))
    values[3, 1] = np.nan
    back = decode_signal(encode_plain(values), 12)
    np.testing.assert_array_equal(back.view(np.int64), values.view(np.int64))


def test_a_blob_of_another_format_or_truncated_is_refused() -> None:
    blob, _ = encode_signal(np.ones((10, 5)) * quantum(-3), 0, PRECISION["force_n"])
    with pytest.raises(BlobError, match="format"):
        decode_signal(b"\x09" + blob[1:], 0)
    with pytest.raises(BlobError):
        decode_signal(blob[:20], 0)
    with pytest.raises(BlobError):
        decode_signal(b"", 0)
    with pytest.raises(BlobError):
        decode_signal(encode_plain(np.ones((4, 5)))[:-8], 0)
