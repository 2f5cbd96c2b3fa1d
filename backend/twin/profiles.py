"""Rig profiles: identified from a stored run in the twin process, stored, listed, compared.

An identification reads the run's commanded pressure, displacement, force and (where the rig
measures it) pressure, and fits every bellow (controller.identification.rig_profile.identify) in
the twin process with its progress reported per bellow; the result is stored as a `rig_profile` row
with the run it came from, its rate and the delay the controller should assume (the largest
dead time found). A run that is not an identification run (mode `identify`) may be used, with a
note saying so: the fit reports what its excitation could not fix.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import Engine
from sqlmodel import Session

from backend.db import crud
from backend.db.models import LIVE_STATUSES, RigProfile
from backend.runconfig.model import RunConfig
from backend.storage import run_samples
from backend.storage.read_slots import heavy_read
from backend.twin.process.pool import Job, TwinPool
from backend.twin.process.tasks import identify_task
from backend.twin.service import pressure_measured
from controller.identification.common import MIN_IDENTIFY_STEPS


class ProfileError(ValueError):
    def __init__(self, message: str, status_code: int = 422) -> None:
        super().__init__(message)
        self.status_code = status_code


def start_identification(
    engine: Engine, pool: TwinPool, *, run_id: int, name: str, notes: str
) -> Job:
    """Start identifying run `run_id` in the twin process; the job's result, once done, is
    {"profile_id": …}. ProfileError (404/409/422) when the run cannot be identified."""
    with heavy_read(), Session(engine) as session:
        run = crud.get_run(session, run_id=run_id)
        if run is None:
            raise ProfileError(f"run {run_id} not found", 404)
        if run.status in LIVE_STATUSES:
            raise ProfileError(f"run {run_id} is {run.status}: identify it once it has ended", 409)
        if run.config is None:
            raise ProfileError(f"run_id: run {run_id} has no stored configuration")
        config = RunConfig.from_dict(run.config)
        _, _, fields = run_samples.read_samples(session.connection(), run_id=run_id)
        measured = pressure_measured(session, run_id, config)
    steps = fields["disp_m"].shape[0]
    if steps < MIN_IDENTIFY_STEPS:
        raise ProfileError(
            f"run_id: run {run_id} has {steps} stored steps; an identification needs at least "
            f"{MIN_IDENTIFY_STEPS} (run mode 'identify' for 60 s at 100 Hz)"
        )
    note = (
        ""
        if config.mode == "identify"
        else (
            f"run {run_id} is a {config.mode} run, not an identification run: parameters its "
            "excitation cannot fix are reported as defaults"
        )
    )

    def store(result: dict[str, Any]) -> dict[str, Any]:
        identification = dict(result)
        if note:
            identification["notes"] = [*identification.get("notes", []), note]
        row = RigProfile(
            name=name or f"identified from run {run_id}",
            notes=notes,
            source_run_id=run_id,
            rate_hz=config.rate_hz,
            delay_s=float(identification["delay_s"]),
            identification=identification,
        )
        with Session(engine) as session:
            profile = crud.create_profile(session, profile=row)
        return {"profile_id": profile.id, "notes": identification.get("notes", [])}

    args = (
        config.to_dict(),
        fields["pressure_cmd_pa"],
        fields["disp_m"],
        fields["force_n"],
        fields["pressure_pa"] if measured else None,
    )
    return pool.submit("identify", identify_task, *args, on_done=store)


def compare_profiles(profiles: list[RigProfile]) -> dict[str, Any]:
    """The parameter table of some profiles: one row per (bellow, parameter) with each
    profile's value, source and 95 % half-width, and the spread across profiles (max/min − 1)."""
    rows: list[dict[str, Any]] = []
    n_bellows = max((len((p.identification or {}).get("bellows", [])) for p in profiles), default=0)
    names: list[str] = []
    for p in profiles:
        for bellow in (p.identification or {}).get("bellows", []):
            names.extend(n for n in bellow["sources"] if n not in names)
    for i in range(n_bellows):
        for name in names:
            cells = []
            for p in profiles:
                bellows = (p.identification or {}).get("bellows", [])
                b = bellows[i] if i < len(bellows) else None
                cells.append(
                    None
                    if b is None
                    else {
                        "value": b["params"].get(name),
                        "source": b["sources"].get(name),
                        "ci95": b["ci95"].get(name),
                    }
                )
            values = [c["value"] for c in cells if c is not None and c["value"] is not None]
            positive = [v for v in values if v > 0]
            spread = max(positive) / min(positive) - 1 if len(positive) >= 2 else None
            rows.append({"bellow": i, "parameter": name, "profiles": cells, "spread": spread})
    return {
        "profiles": [{"id": p.id, "name": p.name, "delay_s": p.delay_s} for p in profiles],
        "rows": rows,
    }
