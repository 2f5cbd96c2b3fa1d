"""What runs on a Dask worker imports only the run configuration, loop, hardware and controller."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WORKER_SIDE = ROOT / "backend" / "studies" / "execute.py"
ALLOWED = ("backend.runconfig", "loop", "hardware", "controller", "numpy", "scipy", "pydantic")


def test_the_worker_side_of_a_study_imports_no_database_and_no_web_framework() -> None:
    modules = set()
    for node in ast.walk(ast.parse(WORKER_SIDE.read_text())):
        if isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            modules.add(node.module)
    assert modules, "no imports found: the test would pass on anything"
    bad = sorted(
        m
        for m in modules
        if m.split(".")[0] not in sys.stdlib_module_names
        and m != "__future__"
        and not any(m == a or m.startswith(a + ".") for a in ALLOWED)
    )
    assert not bad, f"backend/studies/execute.py must import only {ALLOWED}: {bad}"
