"""Layers point one way: backend -> hardware -> controller; controller is numpy + scipy only."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def imported_top_levels(package: str) -> dict[str, set[str]]:
    """Top-level module names imported by each file of a package (absolute imports only)."""
    found: dict[str, set[str]] = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        names: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
        found[str(path.relative_to(ROOT))] = names
    return found


def test_controller_imports_only_numpy_scipy_and_stdlib():
    allowed = {"numpy", "scipy", "controller"} | set(sys.stdlib_module_names)
    bad = {
        f: sorted(n - allowed) for f, n in imported_top_levels("controller").items() if n - allowed
    }
    assert not bad, f"controller/ must import only numpy, scipy and the stdlib: {bad}"


@pytest.mark.parametrize(
    "forbidden", ["backend", "fastapi", "sqlmodel", "sqlalchemy", "viser", "uvicorn", "starlette"]
)
def test_hardware_knows_nothing_of_the_service(forbidden):
    bad = [f for f, n in imported_top_levels("hardware").items() if forbidden in n]
    assert not bad, f"hardware/ must not import {forbidden}: {bad}"


def test_controller_does_not_reach_up():
    bad = [f for f, n in imported_top_levels("controller").items() if n & {"hardware", "backend"}]
    assert not bad
