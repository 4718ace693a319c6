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
