"""Answers as tables: pyarrow Tables and pandas DataFrames (pandas is optional: only the methods
that return a DataFrame need it, and say so when it is missing).

Sample columns are the CSV export's (backend/storage/exports.py): `step`, `t_s`, then
`<signal>_<bellow>` for ref_m, admit_ref_m, disp_m, vel_m_s, force_n, pressure_cmd_pa and
pressure_pa, bellow 0..4, SI units; a DataFrame of samples is indexed by nothing (step is a
column), exactly as `pandas.read_parquet` of the export would give it."""

from __future__ import annotations

import io
from typing import TYPE_CHECKING, Any

import pyarrow as pa
import pyarrow.parquet as pq

if TYPE_CHECKING:
    import pandas as pd

    from backend.api.public import RunPublic
    from backend.api.schemas import ComparePublic

#: Run fields a runs table shows, in this order (the rest of RunPublic is in `config`).
RUN_COLUMNS = [
    "id", "name", "operator", "object", "mode", "status", "reason", "created_at",
    "started_at", "ended_at", "n_samples", "data_incomplete", "source_run_id",
]  # fmt: skip


def pandas() -> Any:
    """pandas, or an ImportError that says how to get it."""
    try:
        import pandas as pd
    except ImportError as exc:  # pragma: no cover - pandas is in the dev environment
        raise ImportError(
            "this method returns a pandas DataFrame: pip install pandas (or use the Arrow "
            "method beside it, e.g. run.arrow())"
        ) from exc
    return pd


def parquet_table(data: bytes) -> pa.Table:
    """A Parquet file's bytes as an Arrow table (the columns and units as stored)."""
    # pre_buffer off: the bytes are in memory already, so read-ahead gains nothing, and a
    # parquet thread still running at interpreter exit aborts the process (SIGABRT, "terminate
    # called without an active exception": apache/arrow#34314, seen once here on the example).
    # A mitigation of a bug not understood upstream, not a proven fix.
    return pq.read_table(io.BytesIO(data), pre_buffer=False)


def samples_frame(table: pa.Table) -> pd.DataFrame:
    """Sample columns as float64 (step int64), without copying where Arrow allows."""
    pandas()
    return table.to_pandas()


def runs_frame(runs: list[RunPublic]) -> pd.DataFrame:
    """One row per run (RUN_COLUMNS, then admittance_enabled from its config, the duration
    and rate it was asked for, and its metrics flattened as metric_<name>)."""
    pd = pandas()
    rows = []
    for run in runs:
        row: dict[str, Any] = {name: getattr(run, name) for name in RUN_COLUMNS}
        config = run.config or {}
        row["admittance_enabled"] = (config.get("admittance") or {}).get("enabled")
        row["duration_s"] = config.get("duration_s")
        row["rate_hz"] = config.get("rate_hz")
        for name, value in (run.metrics or {}).items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                row[f"metric_{name}"] = value
        rows.append(row)
    columns = [*RUN_COLUMNS, "admittance_enabled", "duration_s", "rate_hz"]
    return pd.DataFrame(rows, columns=None if rows else columns)


def compare_frame(comparison: ComparePublic) -> pd.DataFrame:
    """The paper's Table 3/4: a row per metric (bellow-averaged, SI), a column for the
    baseline and one for the other run (each named by its label: what differs), the change
    in % from the baseline, and the paper's change for its objects (NaN where it has none).
    attrs: the threshold, both runs, warnings and the whole comparison."""
    pd = pandas()
    base, other = comparison.runs["baseline"], comparison.runs["other"]
    base_label = f"run {base.id}: {base.label}"
    other_label = f"run {other.id}: {other.label}"
    paper = (comparison.paper or {}).get("metrics") or {}
    rows = {}
    for name, metric in comparison.metrics.items():
        figures = paper.get(name) or {}
        rows[name] = {
            base_label: metric.baseline,
            other_label: metric.other,
            "change_pct": metric.change_pct,
            "paper_change_pct": figures.get("change_pct", _mid(figures)),
        }
    frame = pd.DataFrame.from_dict(rows, orient="index", dtype=float)
    frame.index.name = "metric"
    frame.attrs.update(
        force_threshold_n=comparison.force_threshold_n,
        baseline=base.id,
        other=other.id,
        warnings=list(comparison.warnings),
        comparison=comparison.model_dump(mode="json"),
    )
    return frame


def _mid(figures: dict[str, Any]) -> float | None:
    """The middle of the paper's range (it gives some changes as "-35 to -39 %")."""
    span = figures.get("change_pct_range")
    return None if not span else (float(span[0]) + float(span[-1])) / 2


def records_frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Plain records (a study's points, say) as a DataFrame, nested dicts flattened a.b."""
    pd = pandas()
    return pd.json_normalize(rows) if rows else pd.DataFrame()


def front_frame(summary: dict[str, Any], group: str) -> pd.DataFrame:
    """A study group's Pareto front: a row per candidate on it (its gains, mean force change
    %, tracking RMS m), the recommended one marked."""
    pd = pandas()
    found = summary["groups"][group]
    by_id = {c["candidate"]: c for c in found["candidates"]}
    rows = []
    for candidate in found["front"]:
        figures = by_id[candidate]
        row = {"candidate": candidate, **figures["params"]}
        row["mean_force_change_pct"] = figures["mean_force_change_pct"]
        row["tracking_rms_m"] = figures["tracking_rms_m"]
        row["recommended"] = candidate == found["recommended"]
        rows.append(row)
    return pd.DataFrame(rows).set_index("candidate") if rows else pd.DataFrame()


def overlay_frame(twin: dict[str, Any]) -> pd.DataFrame:
    """A twin overlay: a row per plotted step (`t_s`), measured and simulated columns per
    signal and bellow (`<signal>_measured_<i>`, `<signal>_simulated_<i>`, SI); attrs hold the
    NRMSE per signal and bellow, a note per signal (why it has none), what the twin plays."""
    pd = pandas()
    columns: dict[str, Any] = {"t_s": twin["t_s"]}
    nrmse, notes = {}, {}
    for name, signal in twin["signals"].items():
        for side in ("measured", "simulated"):
            for i, series in enumerate(zip(*signal[side], strict=True)):
                columns[f"{name}_{side}_{i}"] = series
        nrmse[name], notes[name] = signal["nrmse"], signal.get("note")
    frame = pd.DataFrame(columns)
    frame.attrs.update(
        nrmse=nrmse, notes=notes, plays=twin.get("plays"), n_steps=twin.get("n_steps")
    )
    return frame


def preview_frame(preview: dict[str, Any]) -> pd.DataFrame:
    """A protocol preview: a row per bin (`t_s`, its step and admittance), the reference's
    min and max per bellow in m (`ref_min_m_<i>`, `ref_max_m_<i>`); attrs hold the steps."""
    pd = pandas()
    columns: dict[str, Any] = {"t_s": preview["t_s"], "step": preview["step"]}
    columns["admittance"] = preview["admittance"]
    for key in ("min", "max"):
        for i, series in enumerate(zip(*preview[f"ref_{key}_mm"], strict=True)):
            columns[f"ref_{key}_m_{i}"] = [v * 1e-3 for v in series]
    frame = pd.DataFrame(columns)
    frame.attrs.update(name=preview["name"], steps=preview["steps"], rate_hz=preview["rate_hz"])
    return frame


def step_metrics_frame(answer: dict[str, Any]) -> pd.DataFrame:
    """GET .../metrics?by=step: a row per protocol step (its index, name, span and every
    metric); attrs: the run and its force threshold (N)."""
    pd = pandas()
    frame = pd.DataFrame(answer["steps"])
    frame.attrs.update(run_id=answer["run_id"], force_threshold_n=answer["force_threshold_n"])
    return frame
