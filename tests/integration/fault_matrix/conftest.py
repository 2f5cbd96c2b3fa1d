"""The fault matrix's table: every test adds a row; at the end of the session the table goes to
test-output/fault_matrix.md and to pytest's terminal summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

HERE = Path(__file__).resolve().parent
OUTPUT = HERE.parents[2] / "test-output" / "fault_matrix.md"

ROWS: list[dict[str, Any]] = []
COLUMNS = (
    "fault",
    "e-stop answered (ms)",
    "vent applied (ms)",
    "outcome",
    "samples kept / produced",
    "final status",
    "notes",
)


def table() -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for row in ROWS:
        lines.append("| " + " | ".join(str(row.get(c, "")) for c in COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if not ROWS:
        return
    text = table()
    OUTPUT.parent.mkdir(parents=True, exist_ok=True)
    OUTPUT.write_text("# Fault matrix (real server, real worker, temporary database)\n\n" + text)
    terminalreporter.section("fault matrix")
    terminalreporter.write(text)
    terminalreporter.write_line(f"(written to {OUTPUT})")


@pytest.fixture
def matrix_row() -> Any:
    """A dict the test fills; appended to the table whether the test passes or not."""
    row: dict[str, Any] = {}
    yield row
    if row:
        ROWS.append(row)
