"""Progress of a wait: tqdm's bar (tqdm.auto: a widget in Jupyter, a line redrawn in a
terminal), or a plain line per tenth when tqdm is missing; `progress` may also be a callable
`(done, total)` of the caller's, or False for nothing."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

ProgressArg = bool | Callable[[float, float], Any]


class Progress:
    """done of total in `unit`s, shown as `progress` says (module docstring)."""

    def __init__(self, progress: ProgressArg, label: str, unit: str) -> None:
        self.callback = progress if callable(progress) else None
        self.show = progress is True
        self.label = label
        self.unit = unit
        self.bar: Any = None
        self.shown_tenth = -1

    def update(self, done: float, total: float) -> None:
        if self.callback is not None:
            self.callback(done, total)
        if not self.show or total <= 0:
            return
        if self.bar is None:
            self.bar = _bar(self.label, total, self.unit)
        if self.bar is not None:
            shown = min(done, total)
            if (shown, total) != (self.bar.n, self.bar.total):
                self.bar.total = total
                self.bar.n = shown
                self.bar.refresh()
            return
        tenth = int(10 * min(done, total) / total)
        if tenth != self.shown_tenth:
            self.shown_tenth = tenth
            sys.stderr.write(f"{self.label}: {done:.0f}/{total:.0f} {self.unit}\n")

    def close(self, message: str = "") -> None:
        if self.bar is not None:
            if message:
                self.bar.set_postfix_str(message, refresh=False)
            self.bar.close()
            self.bar = None
        elif self.show and message:
            sys.stderr.write(f"{self.label}: {message}\n")


def _bar(label: str, total: float, unit: str) -> Any:
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=label, unit=unit, dynamic_ncols=True, leave=True)
