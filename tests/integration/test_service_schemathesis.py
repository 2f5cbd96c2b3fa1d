"""Schemathesis against the live service's own OpenAPI document, every check (no 5xx, responses
that match their schema, the documented status codes and content types, 405s with a true Allow
header, refused schema-violating input, stateful sequences), with a bounded number of examples
and a fixed seed so the run is reproducible and takes ~30 s.

One check is configured: positive_data_acceptance also accepts 422, since some inputs that fit
the schema break a domain rule the schema cannot express (gains above the rate's Nyquist
limit, t1 < t0, a fit that does not converge); each such 422 names its reason."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from service_fixtures import Service

pytest_plugins = ["service_fixtures"]

CONFIG = """
[checks.positive_data_acceptance]
expected-statuses = ["2xx", "3xx", "401", "403", "404", "409", "422"]
"""
MAX_EXAMPLES = 30
SEED = 1


def test_schemathesis_finds_no_failure(service: Service, tmp_path: Path) -> None:
    config = tmp_path / "schemathesis.toml"
    config.write_text(CONFIG)
    cmd = [
        sys.executable, "-m", "schemathesis.cli", "--config-file", str(config), "run",
        f"{service.url}/openapi.json", "--checks", "all", "--max-examples", str(MAX_EXAMPLES),
        "--seed", str(SEED), "--generation-database", "none", "--no-color",
    ]  # fmt: skip
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    out = result.stdout + result.stderr
    assert result.returncode == 0, out[-6000:]
    assert "generated" in out, out[-2000:]  # it really ran cases
    log = service.log_path.read_text()
    assert "Traceback" not in log, log[-4000:]
