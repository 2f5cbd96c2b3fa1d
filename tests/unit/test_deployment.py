"""The deployment files stay valid: `docker-compose config` parses them, the Dockerfile is sound.

Needs Debian's `docker-compose` (1.29, checks a file without any engine). Missing, the test fails:
install it with `apt-get install -y docker-compose` (.ci/run does).
"""

from __future__ import annotations

import fnmatch
import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
SERVE = ["antrum", "serve", "--host", "0.0.0.0", "--port", "8000", "--viser-port", "8080"]


def _compose(tmp_path: Path, *args: str, **env: str) -> subprocess.CompletedProcess[str]:
    binary = shutil.which("docker-compose")
    if binary is None:
        pytest.fail(
            "docker-compose is not installed: `apt-get update && apt-get install -y "
            "docker-compose` (Debian's package validates the compose file without an engine)"
        )
    empty_env_file = tmp_path / "empty.env"  # a developer's .env must not leak into the check
    empty_env_file.write_text("")
    clean = {k: v for k, v in os.environ.items() if not k.startswith("ANTRUM_")}
    return subprocess.run(
        [binary, "--env-file", str(empty_env_file), "-f", str(ROOT / "docker-compose.yml"), *args],
        capture_output=True,
        text=True,
        env={**clean, **env},
        timeout=60,
        check=False,
    )


def _config(tmp_path: Path, **env: str) -> dict[str, Any]:
    done = _compose(tmp_path, "config", ANTRUM_API_TOKEN="t0ken", **env)
    assert done.returncode == 0, done.stderr
    parsed: dict[str, Any] = yaml.safe_load(done.stdout)
    return parsed


def _ports(service: dict[str, Any]) -> set[tuple[int, int]]:
    return {(int(p["published"]), int(p["target"])) for p in service["ports"]}


def test_compose_services_volume_ports_and_environment(tmp_path: Path):
    config = _config(tmp_path)
    services = config["services"]
    assert set(services) == {"antrum", "antrum-serial"}
    assert "antrum-data" in config["volumes"]
    for name, service in services.items():
        assert service["command"] == SERVE, name
        assert _ports(service) == {(8000, 8000), (8080, 8080)}, name
        assert service["volumes"] == ["antrum-data:/data:rw"], name
        env = service["environment"]
        assert env["ANTRUM_DATABASE_URL"] == "sqlite:////data/antrum.db", name
        assert env["ANTRUM_API_TOKEN"] == "t0ken", name
        assert any("/api/status" in part for part in service["healthcheck"]["test"]), name
    assert services["antrum"]["environment"]["ANTRUM_RIG"] == "sim"
    assert "profiles" not in services["antrum"] and "devices" not in services["antrum"]


def test_serial_variant_passes_the_device_through(tmp_path: Path):
    serial = _config(tmp_path)["services"]["antrum-serial"]
    assert serial["profiles"] == ["serial"]
    assert serial["environment"]["ANTRUM_RIG"] == "serial"
    assert serial["environment"]["ANTRUM_SERIAL_PORT"] == "/dev/ttyACM0"
    assert serial["devices"] == ["/dev/ttyACM0:/dev/ttyACM0"]
    moved = _config(tmp_path, ANTRUM_SERIAL_DEVICE="/dev/ttyUSB3")["services"]["antrum-serial"]
    assert moved["devices"] == ["/dev/ttyUSB3:/dev/ttyACM0"]
    listed = _compose(tmp_path, "config", "--profiles", ANTRUM_API_TOKEN="x")
    assert listed.stdout.split() == ["serial"], listed.stderr


def test_compose_refuses_to_run_without_a_token(tmp_path: Path):
    done = _compose(tmp_path, "config")
    assert done.returncode != 0
    assert "ANTRUM_API_TOKEN" in done.stderr


def _instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) of the Dockerfile, continuation lines joined."""
    text = (ROOT / "Dockerfile").read_text().replace("\\\n", " ")
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    return [(ln.split(None, 1)[0].upper(), ln.split(None, 1)[1]) for ln in lines]


def _ignored(path: str) -> bool:
    patterns = [
        ln.strip()
        for ln in (ROOT / ".dockerignore").read_text().splitlines()
        if ln.strip() and not ln.startswith("#")
    ]
    return any(fnmatch.fnmatch(path, p) or fnmatch.fnmatch(path, p + "/*") for p in patterns)


def test_dockerfile_copies_files_that_exist_and_are_not_ignored():
    copies = [args.split() for op, args in _instructions() if op == "COPY"]
    assert copies, "the Dockerfile copies nothing"
    sources = [src for parts in copies for src in parts[:-1]]
    for src in sources:
        assert (ROOT / src).exists(), f"Dockerfile copies {src}, which does not exist"
        assert not _ignored(src), f"Dockerfile copies {src}, which .dockerignore excludes"
    packages = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    for package in packages["packages"]["find"]["include"]:
        assert package.rstrip("*") in sources, f"package {package} is not copied"
    # The service runs the migrations and serves web/ from its source tree.
    assert {"migrations", "alembic.ini", "web", "pyproject.toml"} <= set(sources)
    for ignored in (".venv", ".git", ".env", "data", "tests"):
        assert _ignored(ignored), f"{ignored} would be sent to the build"


def test_dockerfile_base_user_ports_and_command():
    instructions = _instructions()
    ops = [op for op, _ in instructions]
    assert instructions[0] == ("FROM", "python:3.11-slim")
    users = [args for op, args in instructions if op == "USER"]
    assert users and users[-1] not in ("root", "0")
    last_run = max(i for i, op in enumerate(ops) if op == "RUN")
    assert ops.index("USER") > last_run, "switch to the non-root user after the installs"
    exposed = {int(p) for op, args in instructions if op == "EXPOSE" for p in args.split()}
    assert exposed == {8000, 8080}
    cmd = [args for op, args in instructions if op == "CMD"]
    assert json.loads(cmd[-1]) == SERVE
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert "antrum" in scripts


def test_the_container_command_is_a_real_antrum_command():
    done = subprocess.run(
        [sys.executable, "-m", "backend.cli.main", "serve", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    for flag in ("--host", "--port", "--viser-port"):
        assert flag in done.stdout
