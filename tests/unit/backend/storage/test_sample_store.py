"""The block store under the writer's real call pattern: batches of any size, not aligned to
blocks, with gaps, replays and rolled-back transactions. Every committed step is read back once,
sealed blocks never exceed BLOCK_STEPS, and the envelope is exactly the min/max and count of
the stored samples of every bucket of every level."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sqlalchemy import Engine, text
from stored import new_run

from backend.db.engine import make_engine
from backend.db.migrate import upgrade_head
from backend.storage import envelope, run_samples
from backend.storage import reads as sample_reads
from backend.storage.layout import BATCH_COLUMNS, BLOCK_STEPS, PRECISION, SIGNALS

SEALED = "length(summary) > 0"


def rows_of(start: int, n: int, seed: int) -> np.ndarray:
    """A realistic batch: the loop's clock, force on the 1 mN grid, the rest anything."""
    rng = np.random.default_rng(seed)
    batch = rng.normal(0, 1e-2, (n, BATCH_COLUMNS))
    batch[:, 0] = np.arange(start, start + n) * (1 / 100)
    force = slice(21, 26)
    batch[:, force] = np.round(np.abs(rng.normal(0, 0.05, (n, 5))) / 1e-3) * 1e-3
    return batch


def stored(engine: Engine, run_id: int) -> tuple[np.ndarray, np.ndarray]:
    with engine.connect() as conn:
        steps, values = sample_reads.read_range(conn, run_id=run_id, signals=SIGNALS)
    return steps, np.concatenate([values[name] for name in SIGNALS], axis=1)


def check_envelope(engine: Engine, run_id: int) -> None:
    """Each level's buckets equal the reduction of the sealed blocks' samples."""
    with engine.connect() as conn:
        rows = conn.execute(
            text(f"SELECT start_step, n_steps FROM sample_block WHERE run_id = :r AND {SEALED}"),
            {"r": run_id},
        ).all()
        steps, values = sample_reads.read_range(conn, run_id=run_id, signals=SIGNALS)
        sealed = np.zeros(steps.size, dtype=bool)
        for first, n in rows:
            sealed |= (steps >= first) & (steps < first + n)
        steps, values = steps[sealed], np.concatenate([values[s] for s in SIGNALS], axis=1)[sealed]
        for level, size in enumerate(envelope.BUCKET_STEPS):
            top = int(steps.max()) // size + 1 if steps.size else 1
            got = envelope.read_buckets(
                conn, run_id=run_id, level=level, bucket_from=0, bucket_to=top
            )
            expected = envelope.Buckets(top)
            if steps.size:
                ids, count, lo, hi = envelope.reduce_steps(steps, values, size)
                expected.count[ids], expected.lo[ids], expected.hi[ids] = count, lo, hi
            np.testing.assert_array_equal(got.count, expected.count)
            np.testing.assert_array_equal(got.lo, expected.lo)
            np.testing.assert_array_equal(got.hi, expected.hi)


def check_blocks(engine: Engine, run_id: int) -> None:
    with engine.connect() as conn:
        rows = conn.execute(
            text(
                f"SELECT start_step, n_steps, {SEALED} FROM sample_block WHERE run_id = :r "
                "ORDER BY start_step"
            ),
            {"r": run_id},
        ).all()
    ends = [first + n for first, n, _ in rows]
    assert all(first >= end for (first, _, _), end in zip(rows[1:], ends, strict=False))
    assert all(0 < n <= BLOCK_STEPS for _, n, _ in rows)


operations = st.lists(
    st.tuples(st.integers(-300, 400), st.integers(1, 1500), st.booleans()),
    min_size=1,
    max_size=8,
)


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(ops=operations)
def test_any_batches_are_stored_once_each_and_the_envelope_matches(
    engine: Engine, ops: list[tuple[int, int, bool]]
) -> None:
    """ops: (offset of the batch from the end of what was sent so far: a gap if > 0, a replay
    of earlier steps if < 0; its steps; whether its transaction commits)."""
    run_id = new_run(engine)
    expected: dict[int, np.ndarray] = {}
    end = 0
    for seed, (offset, n, commits) in enumerate(ops):
        start = max(0, end + offset)
        batch = rows_of(start, n, seed)
        try:
            with engine.begin() as conn:
                added = run_samples.insert_samples(
                    conn, run_id=run_id, start_step=start, batch=batch
                )
                if not commits:
                    raise RuntimeError("roll this batch back")
        except RuntimeError:
            continue
        fresh = [s for s in range(start, start + n) if s not in expected]
        assert added == 5 * len(fresh)
        for s in fresh:
            expected[s] = batch[s - start]
        end = max(end, start + n)
        check_blocks(engine, run_id)
        check_envelope(engine, run_id)
    reads: dict[str, np.ndarray] = {}
    for phase in ("open", "sealed"):
        if phase == "sealed":
            with engine.begin() as conn:  # (there may be no open tail to seal)
                run_samples.seal_samples(conn, run_id=run_id)
        steps, values = stored(engine, run_id)
        reads[phase] = values
        assert steps.tolist() == sorted(expected)
        if expected:
            sent = np.array([expected[s] for s in steps.tolist()])
            np.testing.assert_array_equal(values[:, 0], sent[:, 0])  # t_s = step · dt
            force = np.round(sent[:, 21:26] * 1e3) / 1e3  # the decimal readings, open or sealed
            np.testing.assert_array_equal(values[:, 21:26], force)
            tolerance = PRECISION["vel_m_s"].tolerance
            assert np.abs(values[:, 16:21] - sent[:, 16:21]).max() <= tolerance
        check_blocks(engine, run_id)
        check_envelope(engine, run_id)
    # a read while the tail is open gives what the same read gives once it is sealed
    np.testing.assert_array_equal(reads["open"], reads["sealed"])


def test_the_writer_pattern_seals_every_full_block_and_leaves_one_open_tail(
    engine: Engine,
) -> None:
    run_id = new_run(engine)
    for start in range(0, 3000, 64):  # the worker's 64-step batches
        with engine.begin() as conn:
            run_samples.insert_samples(
                conn, run_id=run_id, start_step=start, batch=rows_of(start, 64, start)
            )
    with engine.connect() as conn:
        starts, counts, summaries = sample_reads.summaries(conn, run_id=run_id)
    sealed = [s is not None for s in summaries]
    assert starts[: sealed.count(True)].tolist() == [0, 1024]  # 2 sealed blocks, then the tail
    assert counts[:2].tolist() == [BLOCK_STEPS, BLOCK_STEPS] and not any(sealed[2:])
    assert counts[2:].sum() == 3008 - 2048  # one row per batch in the tail
    with engine.begin() as conn:
        assert run_samples.seal_samples(conn, run_id=run_id)
    with engine.connect() as conn:
        starts, counts, summaries = sample_reads.summaries(conn, run_id=run_id)
    assert starts.tolist() == [0, 1024, 2048] and counts.tolist() == [1024, 1024, 960]
    assert all(s is not None for s in summaries)
    check_envelope(engine, run_id)


def test_a_filled_hole_that_joins_two_tails_longer_than_a_block_is_sealed(
    engine: Engine,
) -> None:
    """0..599, then 700..1299 after a gap, then the hole 600..699: one open run of 1300 steps
    (more than a block). A replayed batch 1000..1399 (new from 1300) then seals it rather than
    counting negative room from its start (which stored steps twice)."""
    run_id = new_run(engine)
    sent = np.empty((1400, BATCH_COLUMNS))
    for start, n, fresh in ((0, 600, 600), (700, 600, 600), (600, 100, 100), (1000, 400, 100)):
        batch = rows_of(start, n, start)
        with engine.begin() as conn:
            added = run_samples.insert_samples(conn, run_id=run_id, start_step=start, batch=batch)
        assert added == 5 * fresh
        sent[start + n - fresh : start + n] = batch[n - fresh :]
    check_blocks(engine, run_id)
    check_envelope(engine, run_id)
    steps, values = stored(engine, run_id)
    assert steps.tolist() == list(range(1400))
    np.testing.assert_array_equal(values[:, 0], sent[:, 0])


def test_a_batch_of_the_wrong_shape_is_refused_naming_it(engine: Engine) -> None:
    run_id = new_run(engine)
    with engine.begin() as conn, pytest.raises(ValueError, match=r"batch: expected shape"):
        run_samples.insert_samples(conn, run_id=run_id, start_step=0, batch=np.zeros((3, 35)))
    with engine.begin() as conn, pytest.raises(ValueError, match="start_step"):
        run_samples.insert_samples(conn, run_id=run_id, start_step=-1, batch=np.zeros((3, 36)))


def test_the_model_has_one_blob_column_per_signal() -> None:
    from backend.db.models import SampleBlock

    columns = set(SampleBlock.__table__.columns.keys())  # type: ignore[attr-defined]
    assert set(SIGNALS) <= columns
    assert columns - set(SIGNALS) == {
        "run_id",
        "start_step",
        "n_steps",
        "t_first_s",
        "t_last_s",
        "summary",
    }


def test_a_second_database_with_the_same_run_id_is_independent(tmp_path: object) -> None:
    """The store keeps nothing between calls that could leak from one database to another."""
    engines = []
    for name in ("a.db", "b.db"):
        url = f"sqlite:///{tmp_path}/{name}"  # type: ignore[str-bytes-safe]
        upgrade_head(url)
        engines.append(make_engine(url))
    ids = [new_run(e) for e in engines]
    assert ids[0] == ids[1]
    for seed, e in enumerate(engines):
        for start in range(0, 1100, 100):
            with e.begin() as conn:
                run_samples.insert_samples(
                    conn, run_id=ids[0], start_step=start, batch=rows_of(start, 100, seed * 99)
                )
    a, b = stored(engines[0], ids[0])[1], stored(engines[1], ids[1])[1]
    assert a.shape == b.shape and not np.array_equal(a[:, 1:], b[:, 1:])
    np.testing.assert_array_equal(a[:, 0], b[:, 0])
