"""Schemathesis with every check and every phase against a server without a token, on two
stored runs and a finished study made first (tests/support/schemathesis_run.py says what it
checks and which 422s a rule of the domain decides)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from schemathesis_run import SMALL_RUNS, config, run_schemathesis, seed_data

if TYPE_CHECKING:
    from harness import ServiceFactory


def test_schemathesis_finds_no_failure_without_a_token(
    service_factory: ServiceFactory, tmp_path: Path
) -> None:
    service = service_factory(env=SMALL_RUNS, db_name="open.db")
    parameters, deletes = seed_data(service)
    run_schemathesis(service, "open", config(parameters, deletes), [], tmp_path)
