"""The install is locked: every dependency pinned in the lock files, the two locks agreeing,
every install reading them, and this environment being what they say."""

from __future__ import annotations

import re
import tomllib
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[2]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;]+)")


def _pins(name: str) -> dict[str, Version]:
    pins = {}
    for line in (ROOT / name).read_text().splitlines():
        if match := _PIN.match(line):
            pins[canonicalize_name(match[1])] = Version(match[2])
    return pins


def test_every_declared_dependency_is_pinned_within_its_range() -> None:
    locks = {
        "requirements.lock": PROJECT["dependencies"],
        "requirements-dev.lock": PROJECT["dependencies"] + PROJECT["optional-dependencies"]["dev"],
    }
    for lock, declared in locks.items():
        pins = _pins(lock)
        for spec in map(Requirement, declared):
            name = canonicalize_name(spec.name)
            assert name in pins, f"{spec.name} is not in {lock}: run `make lock`"
            assert spec.specifier.contains(pins[name], prereleases=True), (
                f"{lock} pins {spec.name}=={pins[name]} outside {spec.specifier}: `make lock`"
            )


def test_the_runtime_lock_is_the_dev_lock_without_the_dev_tools() -> None:
    runtime, dev = _pins("requirements.lock"), _pins("requirements-dev.lock")
    assert runtime, "requirements.lock pins nothing"
    differ = {n: (v, dev.get(n)) for n, v in runtime.items() if dev.get(n) != v}
    assert not differ, f"the two locks disagree (runtime, dev): {differ}"


def test_every_install_reads_a_lock() -> None:
    makefile = (ROOT / "Makefile").read_text()
    assert "pip install -q -r requirements-dev.lock" in makefile
    assert "pip install -q --no-deps -e ." in makefile
    dockerfile = (ROOT / "Dockerfile").read_text()
    assert "pip install -r requirements.lock" in dockerfile
    assert "pip install --no-deps -e ." in dockerfile
    installs = re.findall(r"pip install[^\n]*", makefile + dockerfile)
    loose = [i for i in installs if "-r requirements" not in i and "--no-deps" not in i]
    assert loose == ["pip install -q --upgrade pip", "pip install -q uv"], loose


def test_this_environment_is_the_lock() -> None:
    """What `make install` made: each pinned package at its pinned version."""
    wrong = {}
    for name, version in _pins("requirements-dev.lock").items():
        try:
            installed = Version(metadata.version(name))
        except metadata.PackageNotFoundError:
            installed = None
        if installed != version:
            wrong[name] = (str(version), installed and str(installed))
    assert not wrong, f"installed versions differ from requirements-dev.lock: {wrong}"
