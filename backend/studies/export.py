"""A whole study as one table, a row per point: CSV (text, SI units) and Parquet (typed, zstd).

Columns: the point (index, kind, candidate, generation), its scenario (object, mode, variation,
seed), each varied parameter, its status, every bellow-averaged metric (SI) at the threshold it
was scored at, the changes against its baseline (%), the spectral radius of its sampled loop,
whether it ran batched, where and how long it ran, and the run made from it, if any.
"""

from __future__ import annotations

import csv
import io
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from backend.db.study_models import StudyPoint
from backend.studies import plan
from backend.studies.spec import StudySpec
from controller.evaluation.metrics import METRIC_NAMES

_HEAD = ("point_index", "kind", "candidate", "generation", "scenario")
_SCENARIO = ("object", "mode", "variation", "seed")
_TAIL = (
    "status",
    "reason",
    *METRIC_NAMES,
    "force_threshold_n",
    "mean_force_change_pct",
    "peak_force_change_pct",
    "spectral_radius",
    "batched",
    "worker",
    "cpu_s",
    "sim_s",
    "finished_at",
    "run_id",
)
_TYPES = {
    "point_index": pa.int64(),
    "candidate": pa.int64(),
    "generation": pa.int64(),
    "scenario": pa.int64(),
    "seed": pa.int64(),
    "run_id": pa.int64(),
    "batched": pa.bool_(),
    "finished_at": pa.timestamp("us", tz="UTC"),
    **{k: pa.string() for k in ("kind", "object", "mode", "variation", "status", "reason")},
    "worker": pa.string(),
}


def columns(spec: StudySpec) -> list[str]:
    return [*_HEAD, *_SCENARIO, *spec.space, *_TAIL]


def rows(spec: StudySpec, points: list[StudyPoint]) -> list[dict[str, Any]]:
    """One dict per point, keyed by `columns(spec)`."""
    scenarios = plan.scenarios(spec)
    out = []
    for p in points:
        s = scenarios[p.scenario]
        metrics = p.metrics or {}
        params = p.params or {}
        row: dict[str, Any] = {
            "point_index": p.point_index,
            "kind": "baseline" if p.candidate is None else "candidate",
            "candidate": p.candidate,
            "generation": p.generation,
            "scenario": p.scenario,
            "object": s.object,
            "mode": s.mode,
            "variation": s.variation_label,
            "seed": s.seed,
        }
        row |= {name: params.get(name) for name in spec.space}
        row |= {name: getattr(p, name) for name in _TAIL if name not in METRIC_NAMES}
        row |= {name: metrics.get(name) for name in METRIC_NAMES}
        out.append(row)
    return out


def to_csv(spec: StudySpec, points: list[StudyPoint]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns(spec), extrasaction="ignore")
    writer.writeheader()
    for row in rows(spec, points):
        writer.writerow({k: "" if v is None else _text(v) for k, v in row.items()})
    return buffer.getvalue()


def _text(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    if hasattr(value, "isoformat"):
        return str(value.isoformat())
    return str(value)


def to_parquet(spec: StudySpec, points: list[StudyPoint]) -> bytes:
    names = columns(spec)
    table_rows = rows(spec, points)
    arrays = [
        pa.array([r[name] for r in table_rows], type=_TYPES.get(name, pa.float64()))
        for name in names
    ]
    buffer = io.BytesIO()
    pq.write_table(pa.table(arrays, names=names), buffer, compression="zstd")
    return buffer.getvalue()
