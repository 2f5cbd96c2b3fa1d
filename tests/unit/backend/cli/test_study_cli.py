"""What `antrum study` writes: progress as points finish (one line redrawn on a terminal, a
line per change otherwise) and a summary in words (issue 20: it printed `{'done': 14}`)."""

from __future__ import annotations

import io

from backend.cli.study import StudyProgress, counts_in_words, print_summary
from backend.studies.pareto import ALL_OBJECTS


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_counts_in_words_in_status_order() -> None:
    assert counts_in_words({"done": 14}) == "14 points done"
    assert counts_in_words({"done": 1}) == "1 point done"
    assert counts_in_words({"refused": 1, "done": 12, "unstable": 1}) == (
        "12 points done, 1 unstable, 1 refused"
    )
    assert counts_in_words({}) == "no points"


def test_progress_is_plain_lines_off_a_terminal() -> None:
    out = io.StringIO()
    progress = StudyProgress(out)
    for done in (0, 0, 4, 9):
        progress(done, 9)
    lines = out.getvalue().splitlines()
    assert lines[:3] == ["  0/9 points  ETA --", lines[1], lines[2]]
    assert lines[1].startswith("  4/9 points  ETA ") and lines[2].startswith("  9/9 points")
    assert lines[3].startswith("  done in ") and len(lines) == 4  # a repeat draws nothing
    assert "\r" not in out.getvalue()


def test_progress_is_one_line_redrawn_on_a_terminal() -> None:
    out = Terminal()
    progress = StudyProgress(out)
    progress(0, 4)
    assert out.getvalue() == "\r  [" + "." * 30 + "] 0/4 points  ETA --   "
    progress(2, 4)
    progress(4, 4)
    first, last = out.getvalue().split("\n")[:2]
    assert first.count("\r") == 3 and "] 4/4 points" in first
    assert last.startswith("  done in ")


def test_the_summary_says_its_points_in_words() -> None:
    progress = {
        "done": 14,
        "total": 14,
        "counts": {"done": 14},
        "elapsed_s": 13.04,
        "simulated_s": 280.0,
        "cpu_s": 2.1,
        "simulated_s_per_cpu_s": 133.3,
        "note": "",
    }
    group = {"candidates": [], "front": [], "recommended": None}
    summary = {
        "progress": progress,
        "parameters": ["stiffness_n_per_m"],
        "objects": ["gelatin-round"],
        "groups": {ALL_OBJECTS: group},
        "recommended": None,
    }
    out = io.StringIO()
    print_summary(summary, out)
    first = out.getvalue().splitlines()[0]
    assert first == (
        "14 points done (14 of 14 finished) in 13.0 s; simulated 280 s in 2.1 CPU-s "
        "(133x real time per core)"
    )
    assert "{" not in out.getvalue()
