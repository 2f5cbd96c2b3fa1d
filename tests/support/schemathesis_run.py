"""Schemathesis against the live service's own OpenAPI document with every check (no 5xx,
responses that match their schema, the documented status codes, content types and headers,
405s with a true Allow header, schema-valid input accepted and schema-violating input refused,
the token enforced where the document says so, stateful sequences), a bounded number of
examples and a fixed seed so the run is reproducible. Two tests use it, each on a server of its
own so they may run side by side: without a token (test_service_schemathesis_open.py, every
phase) and with one (test_service_schemathesis_token.py). Each run's report goes to
test-output/: schemathesis-LABEL.md (what it printed) and a JUnit file.

The ids schemathesis cannot guess (a stored run, another to compare it with, a study) are made
first and given as parameters, so the checks reach the routes' logic instead of their 404s.

positive_data_acceptance is schemathesis's own (a schema-valid request must not be a 422)
except for the operations below, where a rule of the domain the schema cannot state decides,
and whose 422 names that rule's field."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from harness import Service

REPORTS = Path(__file__).resolve().parents[2] / "test-output"
ACCEPTS_422 = {
    "POST /api/runs": "the loop's own checks: gains below the rate's Nyquist limit, a stable "
    "sampled loop, the trajectory's and the simulator's bounds, the budget, a stored object",
    "GET /api/runs/{run_id}/samples": "t1 >= t0",
    "GET /api/compare": "baseline is a or b",
    "POST /api/calibrations": "a CSV of compression and force that the three-phase fit fits",
    "POST /api/profiles": "a run with enough stored steps to identify",
    "POST /api/studies": "low <= high, the study's size, candidates that can run, labels once",
    "POST /api/studies/{study_id}/apply": "the candidate's gains below the live run's Nyquist",
    "POST /api/protocols": "the steps' own checks (strokes within the travel, gains > 0, a "
    "hold with a way out, an irregular rate its contractions can keep) and a run's length",
    "POST /api/protocols/preview": "as POST /api/protocols",
    "POST /api/queue/items": "each request's checks, as POST /api/runs",
    "PATCH /api/queue/items/{uid}": "the request's checks, as POST /api/runs",
    "POST /api/queue/history/{uid}/requeue": "the request's checks again, as POST /api/runs",
}
#: Examples per operation and phase: the run without a token is the thorough one; with a
#: token the checks are about the token, which every operation's first few examples meet.
MAX_EXAMPLES = {"open": 30, "token": 5}
#: The phases of each run. With a token, not the coverage phase: its cases are the open run's
#: (every boundary and negative value of every field, about 8000 requests, 60 s), and what
#: decides them (the schema, the routes' checks) is the same with a token or without one;
#: the token's own checks (ignored_auth, a 401 without it) run in fuzzing and stateful.
PHASES = {"open": "examples,coverage,fuzzing,stateful", "token": "examples,fuzzing,stateful"}
SEED = 1
TOKEN = "schemathesis-token"
#: The studies schemathesis starts are expected to end within a minute (its seeded one: 5 s),
#: and no run it starts (by POST /api/runs or through the queue, which runs one after another)
#: is longer than 20 000 steps: a twin or a difference of a run re-simulates it whole, and one of
#: hours at 1 kHz took longer than the 60 s a request may (a larger one is the budget's 422).
SMALL_RUNS = {"ANTRUM_STUDY_MAX_S": "60", "ANTRUM_SAMPLE_BUDGET_STEPS": "20000"}


def config(parameters: dict[str, int], deletes: dict[str, int]) -> str:
    """schemathesis.toml: the ids to use (`deletes`: the DELETEs'), and the 422 each
    ACCEPTS_422 operation may answer."""
    lines = ["[parameters]", *(f"{k} = {v}" for k, v in parameters.items())]
    if deletes:
        given = ", ".join(f"{k} = {v}" for k, v in deletes.items())
        lines += ["", "[[operations]]", 'include-method = "DELETE"', f"parameters = {{ {given} }}"]
    accepted = '["2xx", "3xx", "401", "403", "404", "409", "422", "429", "5xx"]'
    for name, rule in ACCEPTS_422.items():
        lines += ["", f"# {rule}", "[[operations]]", f'include-name = "{name}"']
        lines.append(f"checks.positive_data_acceptance.expected-statuses = {accepted}")
    return "\n".join(lines) + "\n"


def seed_data(service: Service) -> tuple[dict[str, int], dict[str, int]]:
    """Three ended runs (one for the DELETEs) and a finished study of one candidate."""
    ids = [service.start_run(object="none", duration_s=1.0, realtime=False)["id"]]
    for _ in range(2):  # one at a time: a run starts once the last has ended
        service.wait_run(ids[-1])
        ids.append(service.start_run(object="none", duration_s=1.0, realtime=False)["id"])
    service.wait_run(ids[-1])
    doomed = ids.pop()
    spec = {"space": {"stiffness_n_per_m": {"values": [300]}}, "base": {"duration_s": 25.0}}
    created = service.client.post("/api/studies", json=spec)
    assert created.status_code == 201, created.text
    study = service.wait_study(created.json()["id"], timeout_s=120.0)
    assert study["status"] == "completed", study
    parameters = {"run_id": ids[0], "against": ids[1], "a": ids[0], "b": ids[1]}
    parameters |= {"study_id": study["id"], "point_index": 0}
    return parameters, {"run_id": doomed, "study_id": study["id"] + 1}


def run_schemathesis(service: Service, label: str, toml: str, headers: list[str], cwd: Path) -> str:
    """One run against `service` from `cwd` (where hypothesis keeps its files); its output and
    JUnit report written under REPORTS."""
    REPORTS.mkdir(exist_ok=True)
    path = REPORTS / f"schemathesis-{label}.toml"
    path.write_text(toml)
    cmd = [
        sys.executable, "-m", "schemathesis.cli", "--config-file", str(path), "run",
        f"{service.url}/openapi.json", "--checks", "all",
        "--max-examples", str(MAX_EXAMPLES[label]), "--seed", str(SEED),
        "--phases", PHASES[label],
        "--generation-database", "none", "--no-color", "--request-timeout", "60",
        "--report", "junit", "--report-junit-path", str(REPORTS / f"schemathesis-{label}.xml"),
        *headers,
    ]  # fmt: skip
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=400, cwd=cwd)
    out = result.stdout + result.stderr
    title = f"# schemathesis --checks all on antrum serve, {label}: exit {result.returncode}"
    (REPORTS / f"schemathesis-{label}.md").write_text(f"{title}\n\n```\n{out}\n```\n")
    assert result.returncode == 0, out[-6000:]
    assert " generated" in out and "passed" in out, out[-2000:]  # it really ran cases
    log = service.log_path.read_text()
    assert "Traceback" not in log, log[-4000:]
    return out
