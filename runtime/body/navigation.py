"""What steers the walk from outside the agent: a crowd's navigation (docs/architecture.md, "The crowd").

A navigation knows where the pedestrians may walk and where they go. Each tick the loop
gives it where the bodies are (the walk's pelvis) and how fast each would walk of its
own accord, and takes back a speed and a turn rate per agent for ``Runtime.steer``, so
the bodies turn, slow and overtake with planted feet; the navigation never moves a body.
It also says who left the walkway this tick and who came in: a newcomer takes over the
slot of one who left, with a preset of its own (the loop draws the person afresh).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from runtime.behaviour.agent import Preset


@dataclass(frozen=True)
class Newcomer:
    agent: int             # the slot it takes over
    preset: Preset         # what it is drawn from
    at_m: np.ndarray       # (2,) where it comes in, world m
    heading_rad: float


@dataclass(frozen=True)
class Steering:
    speed_m_s: np.ndarray   # (n_agents,) desired walking speed
    turn_rad_s: np.ndarray  # (n_agents,) desired turn rate, left positive
    left: tuple[int, ...]   # agents whose person left the walkway this tick (before the newcomers)
    entered: tuple[Newcomer, ...]


class Navigation(Protocol):
    """Construct without I/O; ``open`` once the agents stand at their start; ``step`` every tick."""

    def open(self, dt_s: float, root_xy: np.ndarray, heading_rad: np.ndarray) -> None: ...

    def step(self, dt_s: float, root_xy: np.ndarray, heading_rad: np.ndarray, pace_m_s: np.ndarray,
             rng: np.random.Generator) -> Steering:
        """root_xy (n, 2) m and heading_rad (n,): the bodies now; pace_m_s (n,): each one's own walking speed."""

    def close(self) -> None: ...
