"""Schemathesis with every check against a server with ANTRUM_API_TOKEN, the token sent:
the token is enforced where the document says so and honoured where it is given
(tests/support/schemathesis_run.py says which phases and why)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from schemathesis_run import SMALL_RUNS, TOKEN, config, run_schemathesis

if TYPE_CHECKING:
    from harness import ServiceFactory


def test_schemathesis_finds_no_failure_with_a_token(
    service_factory: ServiceFactory, tmp_path: Path
) -> None:
    service = service_factory(env={**SMALL_RUNS, "ANTRUM_API_TOKEN": TOKEN}, db_name="token.db")
    bearer = ["-H", f"Authorization: Bearer {TOKEN}"]
    run_schemathesis(service, "token", config({}, {}), bearer, tmp_path)
