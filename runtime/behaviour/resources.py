"""Body resources (paper §4.1): the parts an action needs to own while it runs.

A resource set is an ``IntFlag`` value, so "this alternative is free" is
``alt & ~free == 0`` and per-agent free sets are one integer array.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable


class Resource(enum.IntFlag):
    HEAD = 1
    LEFT_ARM = 2
    RIGHT_ARM = 4
    UPPER_TORSO = 8
    LEGS = 16  # owned by walking; no subconscious action may ask for it

    @property
    def label(self) -> str:
        """The config spelling of a single resource (``left_arm``)."""
        return (self.name or "").lower()


SINGLE = tuple(Resource)  # HEAD, LEFT_ARM, RIGHT_ARM, UPPER_TORSO, LEGS in bit order
ALL = Resource(sum(SINGLE))
BY_LABEL = {r.label: r for r in SINGLE}
ARMS = Resource.LEFT_ARM | Resource.RIGHT_ARM


def labels(resources: int) -> list[str]:
    """Config spellings of the resources in a set, in bit order."""
    return [r.label for r in SINGLE if resources & r]


def union(resources: Iterable[Resource]) -> Resource:
    out = Resource(0)
    for r in resources:
        out |= r
    return out
