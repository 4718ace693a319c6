"""Shared helpers for tests (runtimes are built with the public ``runtime.build``)."""

from __future__ import annotations

import numpy as np

from runtime.behaviour.par import EventKind
from runtime.loop import Runtime


def count_events(rt: Runtime, seconds: float) -> dict[str, np.ndarray]:
    """Run and count events of each kind per action (catalog order)."""
    counts = {k.value: np.zeros(len(rt.behaviour.catalog), dtype=np.int64) for k in EventKind}
    for _ in range(int(round(seconds / rt.period_s))):
        for e in rt.tick():
            counts[e.kind.value][e.par.action] += 1
    return counts


def screen(output: str) -> list[str]:
    """The lines a terminal shows for ``output``: a carriage return moves back to the line's start."""
    lines, line, column = [], [], 0
    for char in output:
        if char == "\n":
            lines.append("".join(line).rstrip())
            line, column = [], 0
        elif char == "\r":
            column = 0
        else:
            line[column:column + 1] = [char]
            column += 1
    return lines + (["".join(line).rstrip()] if "".join(line).strip() else [])
