"""A refusal sentence and the field it is about.

A domain refusal is one sentence that starts with the path of the field it is about:
"admittance: mass_kg must be > 0", "trajectory.scale: ...", "trajectory: phase_rad[2] must ...".
`split_sentence` takes the path off (the API's 422 puts it in `loc`, a study names its own field
with it) and leaves the plain words.
"""

from __future__ import annotations

import re

#: "trajectory.scale: ..." or "admittance: mass_kg must ...": the path a sentence starts with,
#: then a snake_case field name that starts its words, with its list index if it has one
#: ("trajectory: phase_rad[2] must ..." -> loc [..., "trajectory", "phase_rad", 2]).
_PATH = re.compile(r"^([A-Za-z_][\w.]*):\s+(.*)$", re.S)
_NAMED = re.compile(r"^([a-z][a-z0-9]*_[a-z0-9_]*)(?:\[(\d+)\])?\s+(.*)$", re.S)


def split_sentence(sentence: str) -> tuple[list[str | int], str]:
    """(path, words) of a refusal: "admittance: mass_kg must be > 0" -> (["admittance",
    "mass_kg"], "must be > 0"); a sentence that names no field -> ([], sentence)."""
    match = _PATH.match(sentence)
    if match is None:  # no path: the field it starts with ("amplitude_m must be ...")
        named = _NAMED.match(sentence)
        if named is None:
            return [], sentence
        field = [named[1]] if named[2] is None else [named[1], int(named[2])]
        return field, named[3]
    # a list index is a number, as in pydantic's loc ("phase_rad.2" from a joined loc)
    path: list[str | int] = [int(p) if p.isdigit() else p for p in match[1].split(".")]
    words = match[2]
    named = _NAMED.match(words)
    if named is not None:
        path += [named[1]] if named[2] is None else [named[1], int(named[2])]
        words = named[3]
    return path, words
