"""`antrum study`: a gain study from a spec file or flags, run on Dask, stored, summarised.

    antrum study spec.json
    antrum study --object gelatin-round --object balloon --vary stiffness_n_per_m=200:3000:8:log \
                 --vary damping_n_s_per_m=80,140,250 --duration-s 60
    antrum study --search optuna --candidates 200 --vary stiffness_n_per_m=100:5000:log ...
    antrum study --resume 3
    antrum study spec.json --service [--url URL]

Flags given with a spec file override its fields. With --service (or --url) the study goes to
the running service instead (POST /api/studies through antrum.client), which runs it in its own
runner; the command follows its progress and prints the same summary.

Without --service the study is stored in the service's database (ANTRUM_DATABASE_URL or
--database-url; migrated first), so the page shows it too; points are
stored as they finish, and Ctrl-C leaves it resumable (--resume ID). It runs on a LocalCluster
of --workers processes, or on a lab's scheduler (--scheduler, ANTRUM_DASK_SCHEDULER). Progress
(points finished/total and the ETA) goes to stderr from the start: one line redrawn on a
terminal, a line per change otherwise; at the end the points by status in words, the
across-objects front and the recommended gains (or --json for the whole summary; --csv /
--parquet write the points).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import signal
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from pydantic import ValidationError
from sqlmodel import Session

from antrum.client import StudyHandle
from backend.cli.service_args import add_service_arguments, client_from
from backend.db.engine import make_engine
from backend.db.migrate import upgrade_head
from backend.db.study_models import Study
from backend.runconfig.resolve import readable
from backend.runs.admission import DatabaseLookups, software_version
from backend.runs.admission import service_defaults as defaults_of
from backend.settings import Settings
from backend.studies import export, plan, store
from backend.studies.execute import STATUSES, lower_priority
from backend.studies.pareto import ALL_OBJECTS
from backend.studies.runner import StudyRunner
from backend.studies.spec import SEARCHES, STUDY_MODES, StudySpec
from backend.studies.summary import study_summary


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", nargs="?", type=Path, help="a study spec (JSON, as POST /api/studies)")
    p.add_argument(
        "--resume", type=int, default=None, metavar="ID", help="run a stored study's pending points"
    )
    p.add_argument("--name", default=None)
    p.add_argument("--object", action="append", default=None, help="repeat for several")
    p.add_argument("--mode", action="append", choices=STUDY_MODES, default=None)
    p.add_argument("--seed", action="append", type=int, default=None, help="repeat for several")
    p.add_argument(
        "--vary",
        action="append",
        default=None,
        metavar="NAME=SPEC",
        help="a parameter: LOW:HIGH[:STEPS][:log] or a list v1,v2,...",
    )
    p.add_argument("--search", choices=SEARCHES, default=None)
    p.add_argument("--candidates", type=int, default=None, help="random/optuna: how many")
    p.add_argument("--search-seed", type=int, default=None)
    p.add_argument("--population", type=int, default=None, help="optuna: a generation's size")
    p.add_argument("--batch-points", type=int, default=None, help="most points per Dask task")
    p.add_argument("--duration-s", type=float, default=None)
    p.add_argument("--rate-hz", type=float, default=None)
    p.add_argument("--scheduler", default=None, help="tcp://host:8786 (ANTRUM_DASK_SCHEDULER)")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster processes")
    p.add_argument("--database-url", default=None)
    p.add_argument("--json", action="store_true", help="print the whole summary as JSON")
    p.add_argument("--csv", type=Path, default=None, help="write every point to this CSV")
    p.add_argument("--parquet", type=Path, default=None, help="... and/or this Parquet file")
    p.add_argument(
        "--service", action="store_true", help="run it on the running service (see --url)"
    )
    add_service_arguments(p)


def parse_vary(text: str) -> tuple[str, dict[str, Any]]:
    """NAME=LOW:HIGH[:STEPS][:log] or NAME=v1,v2,... as a ParameterRange's fields."""
    name, sep, spec = text.partition("=")
    if not sep or not name:
        raise ValueError(f"--vary {text!r}: expected NAME=LOW:HIGH[:STEPS][:log] or NAME=v1,v2")
    try:
        if ":" not in spec:
            return name, {"values": [float(v) for v in spec.split(",") if v]}
        parts = spec.split(":")
        log = parts[-1] == "log"
        if log:
            parts = parts[:-1]
        out: dict[str, Any] = {"low": float(parts[0]), "high": float(parts[1]), "log": log}
        if len(parts) > 2:
            out["steps"] = int(parts[2])
        if len(parts) > 3:
            raise ValueError("too many fields")
        return name, out
    except (ValueError, IndexError) as exc:
        raise ValueError(f"--vary {text!r}: {exc}") from None


def spec_of(args: argparse.Namespace) -> StudySpec:
    """The spec file (if any) with the flags over it, validated."""
    data: dict[str, Any] = json.loads(args.spec.read_text()) if args.spec else {}
    if args.name is not None:
        data["name"] = args.name
    for flag, key in (("object", "objects"), ("mode", "modes"), ("seed", "seeds")):
        if getattr(args, flag):
            data[key] = getattr(args, flag)
    if args.vary:
        data["space"] = dict(parse_vary(v) for v in args.vary)
    search = dict(data.get("search", {}))
    for flag, key in (
        ("search", "kind"),
        ("candidates", "n_candidates"),
        ("search_seed", "seed"),
        ("population", "population"),
        ("batch_points", "batch_points"),
    ):
        if getattr(args, flag) is not None:
            search[key] = getattr(args, flag)
    data["search"] = search
    base = dict(data.get("base", {}))
    if args.duration_s is not None:
        base["duration_s"] = args.duration_s
    if args.rate_hz is not None:
        base["rate_hz"] = args.rate_hz
    data["base"] = base
    try:
        return StudySpec.model_validate(data)
    except ValidationError as exc:
        raise ValueError(readable(exc)) from None


class StudyProgress:
    """Points finished of the total, with the ETA, as they come: one line redrawn in place on
    a terminal, a plain line per change otherwise (a log file, a pipe, CI)."""

    WIDTH = 30

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self.start = time.monotonic()
        self.first: tuple[float, int] | None = None  # (time, done) of the first report
        self.shown: int | None = None

    def __call__(self, done: int, total: int) -> None:
        if done == self.shown:
            return
        self.shown = done
        now = time.monotonic()
        if self.first is None:
            self.first = (now, done)
        t0, d0 = self.first
        rate = (done - d0) / (now - t0) if now > t0 and done > d0 else 0.0
        eta = f"ETA {_duration((total - done) / rate)}" if rate > 0 else "ETA --"
        text = f"{done}/{total} points  {eta}"
        if self.tty:
            filled = int(self.WIDTH * done / max(total, 1))
            bar = "#" * filled + "." * (self.WIDTH - filled)
            self.stream.write(f"\r  [{bar}] {text}   " + ("\n" if done >= total else ""))
        else:
            self.stream.write(f"  {text}\n")
        if done >= total:
            self.stream.write(f"  done in {_duration(now - self.start)}\n")
        self.stream.flush()


def _duration(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f}s"
    return f"{int(seconds // 60)}m{int(seconds % 60):02d}s"


def _create(engine: Any, spec: StudySpec, settings: Settings) -> int:
    with Session(engine) as session:
        plan.check_plannable(spec, defaults_of(settings), DatabaseLookups(session))
        row = Study(
            name=spec.name,
            spec=spec.to_dict(),
            defaults=dataclasses.asdict(defaults_of(settings)),
            n_points=spec.n_points,
            owner="cli",
            software_version=software_version(),
        )
        study = store.create_study(session, study=row)
        assert study.id is not None
        return study.id


def counts_in_words(counts: dict[str, int]) -> str:
    """Points by status in words, in STATUSES' order: "14 points done", "12 points done,
    1 unstable, 1 refused"."""
    order = [*STATUSES, *sorted(set(counts) - set(STATUSES))]
    parts = [f"{counts[status]} {status}" for status in order if counts.get(status)]
    if not parts:
        return "no points"
    first, _, status = parts[0].partition(" ")
    parts[0] = f"{first} point{'' if first == '1' else 's'} {status}"
    return ", ".join(parts)


def print_summary(summary: dict[str, Any], out: TextIO) -> None:
    progress = summary["progress"]
    speed = progress["simulated_s_per_cpu_s"]
    out.write(
        f"{counts_in_words(progress['counts'])} ({progress['done']} of {progress['total']} "
        f"finished) in {progress['elapsed_s']:.1f} s; simulated {progress['simulated_s']:.0f} s "
        f"in {progress['cpu_s']:.1f} CPU-s "
        f"({'n/a' if speed is None else f'{speed:.0f}'}x real time per core)\n"
    )
    if progress["note"]:
        out.write(progress["note"] + "\n")
    names = summary["parameters"]
    group = summary["groups"][ALL_OBJECTS]
    by_id = {c["candidate"]: c for c in group["candidates"]}
    out.write(f"\nPareto front across objects ({', '.join(summary['objects'])}):\n")
    out.write("".join(f"{n:>22}" for n in names) + f"{'force change %':>16}{'tracking mm':>13}\n")
    for c in group["front"]:
        f = by_id[c]
        mark = "  <- recommended" if c == group["recommended"] else ""
        out.write(
            "".join(f"{f['params'][n]:>22.5g}" for n in names)
            + f"{f['mean_force_change_pct']:>16.2f}{f['tracking_rms_m'] * 1e3:>13.4f}{mark}\n"
        )
    rec = summary["recommended"]
    if rec is not None:
        gains = ", ".join(f"{k} {v:.5g}" for k, v in rec["gains"].items())
        out.write(f"\nrecommended gains: {gains}\n")
    else:
        out.write("\nno candidate ran in every scenario: nothing to recommend\n")


def run(args: argparse.Namespace) -> int:
    if args.service or args.url:
        return run_on_service(args)
    settings = Settings()
    url = args.database_url or settings.database_url
    upgrade_head(url)
    engine = make_engine(url)
    if args.resume is not None:
        study_id = args.resume
    else:
        study_id = _create(engine, spec_of(args), settings)
        print(f"study {study_id}", file=sys.stderr)
    lower_priority()  # the CLI's cluster processes inherit it
    stop = {"asked": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(asked=True))
    runner = StudyRunner(
        engine,
        study_id,
        scheduler=args.scheduler or settings.dask_scheduler,
        workers=args.workers or settings.study_workers,
        on_progress=None if args.json else StudyProgress(sys.stderr),
        should_stop=lambda: stop["asked"],
    )
    status = runner.run()
    with Session(engine) as session:
        if runner.stopped:
            store.update_study(session, study_id=study_id, status="stopped", reason="interrupted")
            print(f"\nstopped: resume with antrum study --resume {study_id}", file=sys.stderr)
        study = store.get_study(session, study_id=study_id)
        assert study is not None
        points = store.points(session, study_id=study_id)
        summary = study_summary(study, points)
        spec = StudySpec.model_validate(study.spec)
    if args.csv is not None:
        args.csv.write_text(export.to_csv(spec, points))
    if args.parquet is not None:
        args.parquet.write_bytes(export.to_parquet(spec, points))
    if args.json:
        payload = {"id": study_id, "status": study.status, "reason": study.reason, **summary}
        json.dump(_finite(payload), sys.stdout, indent=2, allow_nan=False, default=str)
        sys.stdout.write("\n")
    else:
        print_summary(summary, sys.stdout)
    engine.dispose()
    return 0 if status == "completed" else 1


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def run_on_service(args: argparse.Namespace) -> int:
    """The study on the running service: started, followed, summarised (module docstring)."""
    if args.resume is not None:
        raise ValueError("--resume runs a study of the local database: drop --service/--url")
    if args.scheduler or args.workers or args.database_url:
        raise ValueError("--scheduler, --workers and --database-url are the service's own")
    spec = spec_of(args)
    with client_from(args) as lab:
        study = lab.studies.start(spec.to_dict())
        print(f"study {study.id} on {lab.url}", file=sys.stderr)
        progress = None if args.json else StudyProgress(sys.stderr)
        study.wait(progress=False if progress is None else (lambda d, t: progress(int(d), int(t))))
        return _service_report(study, args)


def _service_report(study: StudyHandle, args: argparse.Namespace) -> int:
    info = study.refresh()
    if args.csv is not None or args.parquet is not None:
        points = study.points()
        if args.csv is not None:
            points.to_csv(args.csv, index=False)
        if args.parquet is not None:
            points.to_parquet(args.parquet, index=False)
    summary = info.summary or {}
    if args.json:
        payload = {"id": info.id, "status": info.status, "reason": info.reason, **summary}
        json.dump(_finite(payload), sys.stdout, indent=2, allow_nan=False, default=str)
        sys.stdout.write("\n")
    else:
        print_summary(summary, sys.stdout)
    return 0 if info.status == "completed" else 1
