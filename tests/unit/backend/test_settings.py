"""Settings: ANTRUM_ environment variables, validation that names the field, the bind rule and
`antrum serve` flags overriding the environment."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from pydantic import ValidationError

from backend.cli.serve import add_arguments, settings_from_args
from backend.runconfig.request import RunCreate
from backend.runconfig.resolve import NoLookups, resolve
from backend.runconfig.suspension import SuspensionConfig
from backend.runs.admission import service_defaults
from backend.settings import Settings, check_bind, ensure_database_folder, is_loopback, sqlite_path


@pytest.fixture(autouse=True)
def clean_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    for name in list(__import__("os").environ):
        if name.startswith("ANTRUM_"):
            monkeypatch.delenv(name)
    monkeypatch.chdir(tmp_path)  # no stray .env


def test_defaults_are_the_documented_ones() -> None:
    s = Settings()
    assert (s.rig, s.host, s.http_port, s.viser_port) == ("sim", "127.0.0.1", 8000, 8080)
    assert s.database_url == "sqlite:///data/antrum.db"
    assert (s.rate_hz, s.force_limit_n, s.stream_hz, s.api_token) == (18.0, 5.0, 20.0, None)


def test_environment_and_dotenv_set_fields(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("ANTRUM_RATE_HZ", "100")
    monkeypatch.setenv("ANTRUM_VISER_PORT", "0")
    (tmp_path / ".env").write_text("ANTRUM_FORCE_LIMIT_N=0.7\nANTRUM_API_TOKEN=abc\n")
    s = Settings()
    assert s.rate_hz == 100.0 and s.viser_port == 0
    assert s.force_limit_n == 0.7 and s.api_token == "abc"


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("RATE_HZ", "0"),
        ("FORCE_LIMIT_N", "-1"),
        ("HTTP_PORT", "70000"),
        ("STREAM_HZ", "5"),
        ("RIG", "arduino"),
        ("SAMPLE_BATCH", "0"),
        ("PRESSURE_MIN_PA", "10"),
    ],
)
def test_invalid_values_are_refused_naming_the_field(
    monkeypatch: pytest.MonkeyPatch, name: str, value: str
) -> None:
    monkeypatch.setenv(f"ANTRUM_{name}", value)
    with pytest.raises(ValidationError, match=name.lower()):
        Settings()


def test_serial_rig_needs_a_port() -> None:
    with pytest.raises(ValidationError, match="serial_port"):
        Settings(rig="serial")
    assert Settings(rig="serial", serial_port="/dev/ttyACM0").serial_port == "/dev/ttyACM0"


@pytest.mark.parametrize("host", ["127.0.0.1", "127.8.9.1", "::1", "localhost"])
def test_loopback_hosts_need_no_token(host: str) -> None:
    assert is_loopback(host)
    check_bind(host, None)


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.5", "::", "lab-pc.example.org"])
def test_public_hosts_need_a_token(host: str) -> None:
    assert not is_loopback(host)
    with pytest.raises(ValueError, match="ANTRUM_API_TOKEN"):
        check_bind(host, None)
    check_bind(host, "a-token")


def test_sqlite_path_and_folder_creation(tmp_path: Path) -> None:
    assert sqlite_path("sqlite:///data/antrum.db") == Path("data/antrum.db")
    assert sqlite_path("sqlite:///:memory:") is None
    assert sqlite_path("postgresql://h/db") is None
    target = tmp_path / "deep" / "er" / "x.db"
    ensure_database_folder(f"sqlite:///{target}")
    assert target.parent.is_dir() and not target.exists()


def test_serve_flags_override_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ANTRUM_HTTP_PORT", "9000")
    monkeypatch.setenv("ANTRUM_RATE_HZ", "50")
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    s = settings_from_args(parser.parse_args(["--port", "9100", "--viser-port", "0"]))
    assert (s.http_port, s.viser_port, s.rate_hz) == (9100, 0, 50.0)
    s = settings_from_args(parser.parse_args([]))
    assert s.http_port == 9000
    with pytest.raises(ValidationError, match="serial_port"):
        settings_from_args(parser.parse_args(["--rig", "serial"]))


def test_the_labs_suspension_policy_lies_under_every_run_and_a_runs_own_over_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("ANTRUM_SUSPENSION", '{"max_hold_s": 900, "resume_after_s": 5}')
    defaults = service_defaults(Settings())
    assert defaults.suspension == {"max_hold_s": 900.0, "resume_after_s": 5.0}  # only what it set
    lab = resolve(RunCreate(), defaults, NoLookups()).suspension
    own = resolve(RunCreate(suspension={"resume_after_s": 1}), defaults, NoLookups()).suspension
    untouched = SuspensionConfig()
    assert (lab.max_hold_s, lab.resume_after_s) == (900.0, 5.0)
    assert (own.max_hold_s, own.resume_after_s) == (900.0, 1.0)
    assert lab.soft_force_s == own.soft_force_s == untouched.soft_force_s  # the loop's default
    # `antrum serve` rebuilds the settings with its flags over them: the same policy
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    served = settings_from_args(parser.parse_args(["--port", "8001"]))
    assert service_defaults(served).suspension == defaults.suspension
    monkeypatch.delenv("ANTRUM_SUSPENSION")  # unset: the loop's own defaults, all of them
    assert resolve(RunCreate(), service_defaults(Settings()), NoLookups()).suspension == untouched
    served = settings_from_args(parser.parse_args(["--port", "8001"]))
    assert resolve(RunCreate(), service_defaults(served), NoLookups()).suspension == untouched


@pytest.mark.parametrize(
    ("value", "field"),
    [('{"max_hold": 900}', "suspension.max_hold"), ('{"max_hold_s": -1}', "suspension.max_hold_s")],
)
def test_a_wrong_suspension_setting_is_refused_naming_its_field(
    monkeypatch: pytest.MonkeyPatch, value: str, field: str
) -> None:
    monkeypatch.setenv("ANTRUM_SUSPENSION", value)
    with pytest.raises(ValidationError, match=field.replace(".", r"\.")):
        Settings()
