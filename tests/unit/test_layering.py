"""Layers point one way: backend -> loop -> hardware -> controller; controller is numpy, scipy
and the standard library only."""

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


SERVICE_PACKAGES = ["fastapi", "sqlmodel", "sqlalchemy", "viser", "uvicorn", "starlette"]

#: Each layer and the layers above it, which it must never import.
LAYERS = {
    "controller": {"loop", "hardware", "backend"},
    "hardware": {"loop", "backend"},
    "loop": {"backend"},
}


@pytest.mark.parametrize("layer", sorted(LAYERS))
def test_layers_do_not_reach_up(layer):
    above = LAYERS[layer] | set(SERVICE_PACKAGES)
    bad = {f: sorted(n & above) for f, n in imported_top_levels(layer).items() if n & above}
    assert not bad, f"{layer}/ must not import {sorted(above)}: {bad}"


def imported_modules(package: str) -> dict[str, set[str]]:
    """Full module names imported by each file of a package (absolute imports only)."""
    found: dict[str, set[str]] = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        names: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                names.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module)
        found[str(path.relative_to(ROOT))] = names
    return found


def test_the_twin_imports_only_runconfig_hardware_and_controller():
    """backend/twin runs in a process of its own: no database, no HTTP, no worker internals."""
    # backend.process_pool: how a pool's processes are stopped (no database, no HTTP)
    allowed_backend = ("backend.twin", "backend.runconfig", "backend.process_pool")
    bad = {}
    for f, names in imported_modules("backend/twin").items():
        wrong = {
            n
            for n in names
            if (n.startswith("backend") and not n.startswith(allowed_backend))
            or n.split(".")[0] in {"fastapi", "sqlmodel", "sqlalchemy", "starlette", "uvicorn"}
        }
        if wrong:
            bad[f] = sorted(wrong)
    assert not bad, f"backend/twin must import only runconfig, hardware and controller: {bad}"


def test_services_do_not_import_the_api_layer():
    bad = {
        f: sorted(n for n in names if n.startswith("backend.api"))
        for f, names in imported_modules("backend/services").items()
        if any(n.startswith("backend.api") for n in names)
    }
    assert not bad, f"backend/services must not import backend.api: {bad}"
