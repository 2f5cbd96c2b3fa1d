"""`antrum study` as a user runs it, on its own LocalCluster (issue 20): progress on stderr
from the start, a line per change off a terminal; a summary in words; and no Dask warning that
port 8787 is in use when another cluster's dashboard (or anything else) holds it."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ANTRUM = Path(sys.executable).with_name("antrum")
DASHBOARD_PORT = 8787


@pytest.fixture
def port_8787_taken() -> Iterator[None]:
    """Port 8787 held for the test (or already held by something else: as good)."""
    with socket.socket() as held:
        try:
            held.bind(("127.0.0.1", DASHBOARD_PORT))
            held.listen()
        except OSError:
            pass
        yield


def test_a_study_shows_progress_and_its_summary_in_words(
    tmp_path: Path, port_8787_taken: None
) -> None:
    cmd = [str(ANTRUM), "study", "--database-url", f"sqlite:///{tmp_path / 'study.db'}",
           "--object", "gelatin-round", "--vary", "stiffness_n_per_m=400,1600",
           "--duration-s", "20", "--workers", "1"]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "already in use" not in done.stderr, done.stderr
    assert "Warning" not in done.stderr, done.stderr
    lines = done.stderr.splitlines()
    assert lines[0] == "study 1"
    assert lines[1] == "  0/3 points  ETA --", lines  # before the cluster has started
    assert lines[-2].startswith("  3/3 points  ETA "), lines
    assert lines[-1].startswith("  done in "), lines
    assert "\r" not in done.stderr
    first = done.stdout.splitlines()[0]
    assert first.startswith("3 points done (3 of 3 finished) in "), first
    assert "{" not in done.stdout
