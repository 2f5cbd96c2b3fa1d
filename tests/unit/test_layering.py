"""Layers point one way: backend -> loop -> hardware -> controller; controller is numpy, scipy
and the standard library only; no two classes share a name."""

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


#: backend/ in tiers, lowest first: a package imports only packages of lower tiers. The worker
#: and the twin's process run in processes of their own and sit below the database.
BACKEND_TIERS = [
    ["runconfig"],
    ["settings", "heap", "process_pool"],
    ["db", "worker", "view", "twin.process"],
    ["storage"],
    ["analysis"],
    ["runs"],
    ["twin", "studies"],
    ["api"],
    ["cli"],
]


def backend_package(module: str) -> str | None:
    """The tier package of a backend module: backend.twin.process.pool -> 'twin.process'."""
    parts = module.split(".")
    if parts[0] != "backend" or len(parts) < 2:
        return None
    if parts[1:3] == ["twin", "process"]:
        return "twin.process"
    return parts[1]


def test_backend_packages_import_only_lower_tiers():
    tier = {name: i for i, names in enumerate(BACKEND_TIERS) for name in names}
    on_disk = {
        backend_package(".".join(p.relative_to(ROOT).with_suffix("").parts))
        for p in (ROOT / "backend").rglob("*.py")
    } - {None, "__init__"}
    assert on_disk <= set(tier), (
        f"backend packages missing from BACKEND_TIERS: {on_disk - set(tier)}"
    )
    bad = {}
    for f, names in imported_modules("backend").items():
        here = backend_package(".".join(Path(f).with_suffix("").parts))
        if here is None or here == "__init__":
            continue
        wrong = sorted(
            n
            for n in names
            if (there := backend_package(n)) not in (None, here) and tier[there] >= tier[here]
        )
        if wrong:
            bad[f] = wrong
    assert not bad, f"backend packages must import only lower tiers ({BACKEND_TIERS}): {bad}"


def test_the_twin_process_and_the_worker_import_no_database_and_no_web_framework():
    """backend/twin/process and backend/worker run in processes of their own: no database, no
    HTTP (the worker's vent path never waits on either)."""
    frameworks = {"fastapi", "sqlmodel", "sqlalchemy", "starlette", "uvicorn"}
    bad = {}
    for package in ("backend/twin/process", "backend/worker"):
        for f, names in imported_modules(package).items():
            wrong = {n for n in names if n.split(".")[0] in frameworks}
            if wrong:
                bad[f] = sorted(wrong)
    assert not bad, f"must not import a database or web framework: {bad}"


def test_no_two_classes_share_a_name():
    """One name, one concept: a class name (dataclass, pydantic model, table, protocol) is
    defined once across controller/, hardware/, loop/ and backend/, so an import or a reader
    can never take one for the other."""
    where: dict[str, list[str]] = {}
    for package in ("controller", "hardware", "loop", "backend"):
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
                if isinstance(node, ast.ClassDef):
                    where.setdefault(node.name, []).append(str(path.relative_to(ROOT)))
    shared = {name: files for name, files in where.items() if len(files) > 1}
    assert not shared, f"classes of one name (rename one to say what it is): {shared}"
