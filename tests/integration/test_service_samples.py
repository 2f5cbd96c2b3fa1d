"""The samples API against the real server: bounded windows (raw or min/max buckets) whose
extremes are the true extremes of any window, a cursor that pages through every sample, the
sizes documented in the OpenAPI, and exports (CSV, Parquet) equal to the stored samples."""

from __future__ import annotations

import csv
import io
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from backend.storage.window import DEFAULT_POINTS, MAX_POINTS
from loop.closed_loop import SAMPLE_FIELDS

if TYPE_CHECKING:
    from harness import Service

RATE_HZ = 100.0
DURATION_S = 60.0
N_STEPS = int(RATE_HZ * DURATION_S)


@pytest.fixture(scope="module")
def long_run(service: Service) -> dict[str, Any]:
    run = service.start_run(
        name="long",
        object="gelatin-round",
        mode="custom",
        duration_s=DURATION_S,
        rate_hz=RATE_HZ,
        realtime=False,
        trajectory={"frequency_hz": 0.5},
    )
    done = service.wait_run(run["id"], timeout_s=120)
    assert done["status"] == "completed" and done["n_samples"] == N_STEPS
    return done


@pytest.fixture(scope="module")
def every_sample(service: Service, long_run: dict[str, Any]) -> dict[str, np.ndarray]:
    """All samples, by paging raw windows with the cursor."""
    steps: list[int] = []
    parts: dict[str, list[Any]] = {name: [] for name in ("t_s", *SAMPLE_FIELDS)}
    params: dict[str, Any] = {"raw": True, "points": 1700}
    while True:
        body = service.client.get(f"/api/runs/{long_run['id']}/samples", params=params).json()
        assert body["kind"] == "raw" and body["n"] <= 1700
        steps.extend(body["step"])
        for name in parts:
            parts[name].extend(body[name])
        if "next_cursor" not in body:
            break
        params["cursor"] = body["next_cursor"]
    out = {name: np.array(values) for name, values in parts.items()}
    out["step"] = np.array(steps)
    return out


def test_the_cursor_pages_through_every_sample_once(every_sample: dict[str, np.ndarray]) -> None:
    np.testing.assert_array_equal(every_sample["step"], np.arange(N_STEPS))
    np.testing.assert_array_equal(every_sample["t_s"], np.arange(N_STEPS) * (1 / RATE_HZ))


def test_a_whole_run_comes_as_buckets_whose_extremes_are_the_runs(
    service: Service, long_run: dict[str, Any], every_sample: dict[str, np.ndarray]
) -> None:
    body = service.client.get(f"/api/runs/{long_run['id']}/samples").json()
    assert body["kind"] == "envelope" and body["n"] <= DEFAULT_POINTS
    assert sum(body["count"]) == N_STEPS
    size = body["bucket_steps"]
    assert body["step"] == [max(0, (s // size) * size) for s in body["step"]]  # on the grid
    for name in SAMPLE_FIELDS:
        lo, hi = np.array(body["min"][name]), np.array(body["max"][name])
        np.testing.assert_array_equal(hi.max(axis=0), every_sample[name].max(axis=0))
        np.testing.assert_array_equal(lo.min(axis=0), every_sample[name].min(axis=0))
        for i, first in enumerate(body["step"]):  # each bucket is exactly its samples' range
            inside = every_sample[name][first : first + body["count"][i]]
            np.testing.assert_array_equal(hi[i], inside.max(axis=0))
            np.testing.assert_array_equal(lo[i], inside.min(axis=0))


@pytest.mark.parametrize(
    ("t0", "t1", "points"),
    [(0.0, 60.0, 7), (3.337, 41.2, 50), (10.0, 10.5, 5), (12.34, 55.55, 333), (59.0, 61.0, 2)],
)
def test_the_max_drawn_of_any_window_is_its_true_max(
    service: Service,
    long_run: dict[str, Any],
    every_sample: dict[str, np.ndarray],
    t0: float,
    t1: float,
    points: int,
) -> None:
    params = {"t0": t0, "t1": t1, "points": points, "fields": ["force_n", "disp_m"]}
    body = service.client.get(f"/api/runs/{long_run['id']}/samples", params=params).json()
    inside = (every_sample["t_s"] >= t0) & (every_sample["t_s"] <= t1)
    assert body["n"] <= points and set(body.get("max", body)) >= {"force_n", "disp_m"}
    for name in ("force_n", "disp_m"):
        drawn = np.array(body["max"][name] if body["kind"] == "envelope" else body[name])
        np.testing.assert_array_equal(drawn.max(axis=0), every_sample[name][inside].max(axis=0))
    if body["kind"] == "envelope":
        assert sum(body["count"]) == inside.sum()
        assert body["t_s"][0] >= t0 and body["t_end_s"][-1] <= t1


def test_a_small_window_is_every_sample_in_it(
    service: Service, long_run: dict[str, Any], every_sample: dict[str, np.ndarray]
) -> None:
    params = {"t0": 20.0, "t1": 29.995, "points": 1000}
    body = service.client.get(f"/api/runs/{long_run['id']}/samples", params=params).json()
    assert body["kind"] == "raw" and body["step"] == list(range(2000, 2999 + 1))
    for name in SAMPLE_FIELDS:
        np.testing.assert_array_equal(body[name], every_sample[name][2000:3000])


def test_sizes_are_bounded_and_documented(service: Service, long_run: dict[str, Any]) -> None:
    url = f"/api/runs/{long_run['id']}/samples"
    biggest = service.client.get(url, params={"points": MAX_POINTS})
    assert biggest.status_code == 200 and biggest.json()["n"] <= MAX_POINTS
    assert len(biggest.content) < 30e6
    for bad, named in (
        ({"points": MAX_POINTS + 1}, "points"),
        ({"points": 0}, "points"),
        ({"fields": "speed"}, "fields"),
        ({"cursor": -3}, "cursor"),
        ({"t0": 5, "t1": 2}, "t1"),
    ):
        response = service.client.get(url, params=bad)
        assert response.status_code == 422 and named in response.text, (bad, response.text)
    spec = service.client.get("/openapi.json").json()
    parameters = {
        p["name"]: p for p in spec["paths"]["/api/runs/{run_id}/samples"]["get"]["parameters"]
    }
    assert parameters["points"]["schema"]["default"] == DEFAULT_POINTS
    assert parameters["points"]["schema"]["maximum"] == MAX_POINTS
    assert {"t0", "t1", "fields", "raw", "cursor"} <= set(parameters)
    assert "/api/runs/{run_id}/samples.parquet" in spec["paths"]


def test_csv_and_parquet_hold_the_stored_samples(
    service: Service, long_run: dict[str, Any], every_sample: dict[str, np.ndarray]
) -> None:
    run_id = long_run["id"]
    text = service.client.get(f"/api/runs/{run_id}/samples.csv").text
    rows = list(csv.reader(io.StringIO(text)))
    header = rows[0]
    values = np.array(rows[1:], dtype=float)
    response = service.client.get(f"/api/runs/{run_id}/samples.parquet")
    assert response.status_code == 200
    assert "parquet" in response.headers["content-type"]
    table = pq.read_table(io.BytesIO(response.content))
    assert table.column_names == header and table.num_rows == N_STEPS
    assert str(table.schema.field("step").type) == "int64"
    assert table.schema.field("force_n_0").metadata == {b"unit": b"N"}
    for j, column in enumerate(header):  # the text parses to the very floats of the Parquet file
        np.testing.assert_array_equal(values[:, j], table.column(column).to_numpy(), column)
    np.testing.assert_array_equal(values[:, 0], every_sample["step"])
    for name in SAMPLE_FIELDS:
        cols = [header.index(f"{name}_{b}") for b in range(5)]
        np.testing.assert_array_equal(values[:, cols], every_sample[name])
    assert len(response.content) < len(text)  # typed and compressed (figures: bench_storage)


def test_pandas_and_polars_read_the_parquet_file(
    service: Service, long_run: dict[str, Any], every_sample: dict[str, np.ndarray]
) -> None:
    import pandas as pd
    import polars as pl

    content = service.client.get(f"/api/runs/{long_run['id']}/samples.parquet").content
    frames = {"pandas": pd.read_parquet(io.BytesIO(content))}
    frames["polars"] = pl.read_parquet(io.BytesIO(content)).to_pandas()
    for lib, frame in frames.items():
        assert frame.shape == (N_STEPS, 2 + 5 * len(SAMPLE_FIELDS)), lib
        assert str(frame["step"].dtype) == "int64" and str(frame["force_n_2"].dtype) == "float64"
        np.testing.assert_array_equal(frame["force_n_2"].to_numpy(), every_sample["force_n"][:, 2])


def test_an_export_taken_during_a_run_says_it_is_partial(
    service: Service, long_run: dict[str, Any]
) -> None:
    done = service.client.get(f"/api/runs/{long_run['id']}/samples.csv")
    assert done.headers["x-antrum-run-status"] == "completed"
    assert f'filename="run-{long_run["id"]}.csv"' in done.headers["content-disposition"]
    run = service.start_run(object="gelatin-round", duration_s=30.0, rate_hz=50.0, realtime=True)
    service.wait_steps(run["id"], 25)
    for suffix in ("csv", "parquet"):
        live = service.client.get(f"/api/runs/{run['id']}/samples.{suffix}")
        assert live.status_code == 200 and live.headers["x-antrum-run-status"] == "running"
        name = f'filename="run-{run["id"]}-partial.{suffix}"'
        assert name in live.headers["content-disposition"], suffix
    so_far = service.client.get(f"/api/runs/{run['id']}/samples.csv").text
    rows = list(csv.reader(io.StringIO(so_far)))
    assert rows[0][:2] == ["step", "t_s"] and len(rows) > 1  # the steps stored so far
    assert service.client.post(f"/api/runs/{run['id']}/stop", json={}).status_code == 200
    ended = service.wait_run(run["id"])
    after = service.client.get(f"/api/runs/{run['id']}/samples.csv")
    assert after.headers["x-antrum-run-status"] == ended["status"] == "stopped"
    final = list(csv.reader(io.StringIO(after.text)))
    # the steps stored so far, with the values the whole run's export has for them
    assert final[0] == rows[0]
    so_far_values = np.array(rows[1:], dtype=float)
    np.testing.assert_array_equal(so_far_values, np.array(final[1 : len(rows)], dtype=float))
    assert f'filename="run-{run["id"]}.csv"' in after.headers["content-disposition"]
    assert len(list(csv.reader(io.StringIO(after.text)))) - 1 == ended["n_samples"] >= len(rows) - 1
    spec = service.client.get("/openapi.json").json()
    get = spec["paths"]["/api/runs/{run_id}/samples.csv"]["get"]
    assert "X-Antrum-Run-Status" in get["responses"]["200"]["headers"]


def test_exports_of_an_unknown_run_are_404(service: Service) -> None:
    for suffix in ("csv", "parquet"):
        response = service.client.get(f"/api/runs/987654/samples.{suffix}")
        assert response.status_code == 404 and "not found" in response.json()["detail"]
    # an unknown run is said first, before what is wrong with the window asked of it
    for query in ({}, {"fields": "speed"}, {"t0": 5, "t1": 2}):
        response = service.client.get("/api/runs/987654/samples", params=query)
        assert response.status_code == 404 and "not found" in response.json()["detail"], query
