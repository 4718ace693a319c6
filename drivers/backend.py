"""The Backend protocol every body implements, and the optional capabilities a body declares.

A backend drives joints described by ``runtime.body.joints.JointSpec``. Beyond the
protocol's lifecycle (construct without I/O, ``open``, write/advance/read each tick,
``close`` always), a body may have capabilities, each a small Protocol below. The
runtime checks them once when it is given the backend (``isinstance`` against these
runtime-checkable Protocols), never by probing each tick (docs/architecture.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from runtime.behaviour.resources import Resource
from runtime.body.joints import JointSpec


@dataclass(frozen=True)
class JointState:
    """Measured state. position_rad, velocity_rad_s: (n_agents, n_joints); faults: per-joint messages."""

    position_rad: np.ndarray
    velocity_rad_s: np.ndarray
    faults: dict[str, str]


@dataclass(frozen=True)
class FaultEvent:
    """Something happened to one joint; the loop stamps the time and writes it to the trace."""

    joint: str           # "" for the whole bus
    servo_id: int
    kind: str            # lost | recovered | overload | overheating | electrical_shock | motor_encoder |
                         # input_voltage | watchdog
    resources: Resource  # what the joint serves (to disable on lost/faulted, enable on recovered)
    message: str


@runtime_checkable
class Backend(Protocol):
    """A body: construct without I/O, ``open``, then write/advance/read each tick, ``close`` always.

    ``close`` leaves the body safe (servos: eased to rest, torque off) and may be called twice.
    ``wall_clock`` is True for hardware, whose time moves by itself: the loop then follows the wall clock.
    """

    joints: tuple[JointSpec, ...]
    wall_clock: bool

    def open(self, joints: tuple[JointSpec, ...], n_agents: int, dt_s: float) -> None: ...

    def write(self, targets_rad: np.ndarray) -> None:
        """targets_rad: (n_agents, n_joints). Clamped to limits, rate-limited; NaN raises."""

    def advance(self, dt_s: float) -> None:
        """Let simulated time move by dt_s (a no-op for hardware, whose time moves by itself)."""

    def read(self) -> JointState: ...

    def close(self) -> None: ...


@runtime_checkable
class WalksInWorld(Protocol):
    """A body that walks in a world (the simulated puppet) takes each tick's root motion."""

    def set_root(self, root_m: np.ndarray, heading_rad: np.ndarray) -> None:
        """root_m: (n_agents, 3) pelvis positions in the world; heading_rad: (n_agents,)."""


@runtime_checkable
class LosesJoints(Protocol):
    """A body that can lose joints (a servo rig): which resources its lost joints serve, and what happened."""

    def lost_resources(self) -> Resource:
        """The resources served by joints that are lost or faulted now."""

    def fault_events(self) -> list[FaultEvent]:
        """Fault and recovery events since the last call."""


@runtime_checkable
class Reports(Protocol):
    """A body with a health line for the progress display and the end of a run (bus rate, comm errors, slip)."""

    def status(self) -> str: ...
