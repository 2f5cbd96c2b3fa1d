"""A run's end as stored: status, reason, sample count, metrics from the stored samples, and
whether its data are complete. Runs in the writer thread, after every sample of the run."""

from __future__ import annotations

from sqlmodel import Session

from backend.analysis import metrics as run_metrics
from backend.db import crud
from backend.db.models import utc_now
from backend.storage import run_samples
from backend.storage.layout import N_BELLOWS
from backend.storage.write_ops import EndOp


def store_end(session: Session, op: EndOp) -> None:
    """Store the end of op.run_id. Data are incomplete when the writer recorded a gap, or when
    fewer steps are stored than the worker reported producing."""
    run = crud.get_run(session, run_id=op.run_id)
    if run is None:
        return  # deleted meanwhile: nothing to end
    conn = session.connection()
    n_steps = run_samples.count_samples(conn, run_id=op.run_id) // N_BELLOWS
    metrics = run_metrics.final_metrics(conn, run_id=op.run_id, config=run.config)
    reason = op.reason
    incomplete = bool(run.data_incomplete)
    if op.steps is not None and n_steps < op.steps:
        incomplete = True
    if incomplete:
        produced = "" if op.steps is None else f" of {op.steps}"
        note = f"data incomplete: {n_steps}{produced} steps stored (see the run's gap events)"
        reason = f"{reason}; {note}" if reason else note
    crud.update_run(
        session,
        run_id=op.run_id,
        status=op.status,
        reason=reason[:2000],
        ended_at=op.ended_at or utc_now(),
        n_samples=n_steps,
        metrics=metrics,
        data_incomplete=incomplete,
    )
