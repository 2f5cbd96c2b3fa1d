"""Storage: the packed-batch writer round-trips every value (to its signal's precision),
deletion cascades. The block store itself:
tests/unit/backend/storage/test_sample_store.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sqlalchemy import Engine
from sqlmodel import Session
from stored import new_run

from backend.db import crud
from backend.runs.run_end import store_end
from backend.storage import run_samples
from backend.storage.layout import PRECISION
from backend.storage.writer import SampleWriter
from backend.worker.messages import BATCH_COLUMNS, pack_row, unpack_field
from loop.closed_loop import SAMPLE_FIELDS, Sample

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


def assert_stored(got: np.ndarray, sent: np.ndarray, name: str) -> None:
    """got is what the store keeps of sent: within the signal's stated precision."""
    bound = PRECISION[name].tolerance + np.abs(sent) * 2.0**-52
    assert (np.abs(got - sent) <= bound).all(), name


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    batches=st.lists(
        arrays(np.float64, st.tuples(st.integers(1, 700), st.just(BATCH_COLUMNS)), elements=finite),
        min_size=1,
        max_size=4,
    )
)
def test_batches_round_trip_to_their_precision(engine: Engine, batches: list[np.ndarray]) -> None:
    run_id = new_run(engine, "completed")
    start = 0
    with engine.begin() as conn:
        for batch in batches:
            assert run_samples.insert_samples(
                conn, run_id=run_id, start_step=start, batch=batch
            ) == 5 * len(batch)
            start += len(batch)
    whole = np.concatenate(batches)
    for sealed in (False, True):
        if sealed:
            with engine.begin() as conn:
                assert run_samples.seal_samples(conn, run_id=run_id)
        with engine.connect() as conn:
            steps, t_s, fields = run_samples.read_samples(conn, run_id=run_id)
            assert run_samples.count_samples(conn, run_id=run_id) == 5 * len(whole)
        np.testing.assert_array_equal(steps, np.arange(len(whole)))
        assert_stored(t_s, whole[:, 0], "t_s")
        for name in SAMPLE_FIELDS:
            assert_stored(fields[name], unpack_field(whole, name), name)


def test_pack_row_places_each_field_of_each_bellow() -> None:
    values = {name: np.arange(5) + 10.0 * i for i, name in enumerate(SAMPLE_FIELDS)}
    row = np.empty(BATCH_COLUMNS)
    pack_row(row, Sample(t_s=1.5, **values))
    assert row[0] == 1.5
    for name in SAMPLE_FIELDS:
        np.testing.assert_array_equal(unpack_field(row[None, :], name)[0], values[name])


def test_writer_orders_calls_after_batches_and_counts_rows(engine: Engine) -> None:
    run_id = new_run(engine, "completed")
    writer = SampleWriter(engine, None, end_run=store_end)
    seen: list[int] = []
    batch = np.ones((10, BATCH_COLUMNS))
    writer.put_samples(run_id, 0, batch)
    writer.put_samples(run_id, 10, batch)

    def check() -> None:
        with engine.connect() as conn:
            seen.append(run_samples.count_samples(conn, run_id=run_id))

    writer.call(check)
    assert writer.flush()
    writer.close()
    assert seen == [100] and writer.rows_written == 100 and writer.errors == 0


def test_time_range(engine: Engine) -> None:
    run_id = new_run(engine, "completed")
    batch = np.zeros((50, BATCH_COLUMNS))
    batch[:, 0] = np.arange(50) * 0.1
    with engine.begin() as conn:
        run_samples.insert_samples(conn, run_id=run_id, start_step=0, batch=batch)
    with engine.connect() as conn:
        steps, t_s, _ = run_samples.read_samples(conn, run_id=run_id, t0=1.0, t1=2.0)
        assert run_samples.read_samples(conn, run_id=run_id, t0=9.0)[0].size == 0
    assert steps.tolist() == list(range(10, 21))
    np.testing.assert_array_equal(t_s, np.arange(10, 21) * 0.1)


def test_delete_cascades_to_samples_and_events(engine: Engine) -> None:
    run_id = new_run(engine, "completed")
    with engine.begin() as conn:
        run_samples.insert_samples(
            conn, run_id=run_id, start_step=0, batch=np.zeros((3, BATCH_COLUMNS))
        )
    with engine.begin() as conn:  # a block and its envelope rows
        assert run_samples.seal_samples(conn, run_id=run_id)
    with engine.connect() as conn:
        assert crud.count_rows(conn, table="sample_envelope") > 0
    with Session(engine) as session:
        crud.add_event(session, run_id=run_id, kind="start", message="x")
        assert crud.delete_run(session, run_id=run_id)
        assert not crud.delete_run(session, run_id=run_id)
        assert crud.list_events(session, run_id=run_id) == []
    with engine.connect() as conn:
        assert run_samples.count_samples(conn, run_id=run_id) == 0
        for table in ("sample_block", "sample_envelope"):
            rows = conn.exec_driver_sql(f"SELECT COUNT(*) FROM {table} WHERE run_id = ?", (run_id,))
            assert rows.scalar_one() == 0


def test_list_runs_filters_and_pages(engine: Engine, tmp_path: Path) -> None:
    ids = [new_run(engine, status) for status in ("completed", "failed", "completed")]
    with Session(engine) as session:
        runs, _count = crud.list_runs(session, status="failed")
        assert ids[1] in [r.id for r in runs] and all(r.status == "failed" for r in runs)
        page, total = crud.list_runs(session, limit=2, offset=0)
        assert [r.id for r in page] == [ids[2], ids[1]] and total >= 3
