"""docs/examples/compare_admittance.py, run as a lab user would (a subprocess, ANTRUM_URL, a
headless matplotlib) against a server this test starts."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from harness import REPO

if TYPE_CHECKING:
    from harness import Service

EXAMPLE = REPO / "docs" / "examples" / "compare_admittance.py"


def test_the_example_compares_admittance_off_and_on(service: Service, tmp_path: Path) -> None:
    env = {**os.environ, "ANTRUM_URL": service.url, "MPLBACKEND": "Agg"}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    out = tmp_path / "force.png"
    done = subprocess.run(
        [sys.executable, str(EXAMPLE), "--duration-s", "20", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "admittance off, completed" in done.stdout and "admittance on, completed" in done.stdout
    assert "mean_force_n" in done.stdout and "change_pct" in done.stdout
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert "matplotlib is not installed: no plot" in done.stdout
    else:
        assert out.stat().st_size > 1000
