"""Layers point one way: backend -> loop -> hardware -> controller; controller is numpy, scipy
and the standard library only; antrum.client (a client of the service) imports only pydantic,
httpx, the stdlib, optional pandas/pyarrow/websockets/tqdm and the server's pure model modules,
and only the command line imports it; no two classes share a name."""

from __future__ import annotations

import ast
import subprocess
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
    ["settings", "heap", "process_pool", "notify"],
    ["db", "worker", "view", "twin.process"],
    ["storage"],
    ["analysis"],
    ["runs"],
    ["twin", "studies", "queue"],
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
    for package in ("controller", "hardware", "loop", "backend", "antrum"):
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
                if isinstance(node, ast.ClassDef):
                    where.setdefault(node.name, []).append(str(path.relative_to(ROOT)))
    shared = {name: files for name, files in where.items() if len(files) > 1}
    assert not shared, f"classes of one name (rename one to say what it is): {shared}"


def module_graph() -> dict[str, set[str]]:
    """Each of our modules and the modules of ours it imports, at any level (a function's
    import and one under TYPE_CHECKING count: both are a dependency a reader must follow)."""
    modules: dict[str, Path] = {}
    for package in ("controller", "hardware", "loop", "backend", "antrum"):
        for path in (ROOT / package).rglob("*.py"):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            modules[name.removesuffix(".__init__")] = path

    def ours(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                # `from package import module`: the module; `from module import name`: the module
                targets = [f"{node.module}.{alias.name}" for alias in node.names]
            else:
                continue
            graph[name].update(t for t in map(ours, targets) if t is not None and t != name)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
            elif child not in index:
                index[child] = low[child] = len(index)
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(graph[child]))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return found


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    graph = module_graph()
    assert len(graph) > 150, "the modules were not found: the test would pass on anything"
    assert not cycles(graph), f"modules that import each other: {cycles(graph)}"


#: What antrum.client must never import, even indirectly: the server's frameworks.
SERVER_ONLY = ["fastapi", "starlette", "uvicorn", "sqlmodel", "sqlalchemy", "viser", "dask",
               "distributed", "alembic", "optuna", "numba"]  # fmt: skip
_IMPORT_BLOCKED = """
import sys
for name in {blocked!r}:
    sys.modules[name] = None  # an import of it raises ImportError
import antrum.client
from antrum.client import Client, AsyncClient
Client("http://127.0.0.1:9", check_version=False).close()
print("ok")
"""


def test_the_client_imports_without_the_servers_frameworks():
    """antrum.client in a process where every server framework is blocked: it imports and
    makes a client (the server's *pure* model modules come along, nothing else)."""
    code = _IMPORT_BLOCKED.format(blocked=SERVER_ONLY)
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-3000:]


#: The only module of antrum.client that reaches for the app's toolkit, and only inside the
#: functions that take an app (Client.from_app): starlette's TestClient.
IN_PROCESS = "antrum/client/in_process.py"


#: The server's modules the client may import: models and constants, nothing that serves.
PURE = ("backend.api.public", "backend.api.schemas", "backend.runconfig", "backend.studies.spec",
        "backend.studies.estimate", "backend.studies.pareto")  # fmt: skip


def test_the_client_imports_only_its_allowed_packages():
    allowed = {"antrum", "backend", "controller", "hardware", "loop"} | set(sys.stdlib_module_names)
    allowed |= {"httpx", "pydantic", "numpy", "pyarrow", "pandas", "websockets", "tqdm"}
    bad = {}
    for f, names in imported_top_levels("antrum").items():
        extra = names - allowed - ({"starlette"} if f == IN_PROCESS else set())
        if extra:
            bad[f] = sorted(extra)
    assert not bad, f"antrum/ imports beyond what a client may: {bad}"
    # of our packages, only pure modules: the models, never the service's own machinery
    for f, names in imported_modules("antrum").items():
        service = sorted(n for n in names if n.startswith("backend.") and not n.startswith(PURE))
        assert not service, f"{f} imports the service's modules {service}"


def test_nothing_but_the_command_line_imports_the_client():
    """controller, hardware, loop and backend never import antrum, except backend/cli: the
    `antrum` command is a client of the service (replay, identify, twin, study --service)."""
    bad = {}
    for package in ("controller", "hardware", "loop", "backend"):
        for f, names in imported_top_levels(package).items():
            if "antrum" in names and not f.startswith("backend/cli/"):
                bad[f] = "antrum"
    assert not bad, f"only backend/cli may import antrum: {bad}"
