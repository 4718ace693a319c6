"""The one conformance check (drivers/conformance.py) on every backend: record, and Dynamixel on the emulator."""

from __future__ import annotations

import time

import numpy as np
import pytest
from test_rig import on_a_busy_host

from drivers.backend import JointState
from runtime.body.joints import JointSpec, limits
from drivers.conformance import ConformanceError, check_backend
from drivers.dynamixel.backend import DynamixelBackend
from drivers.dynamixel.emulator import EmulatedBus, ServoSpec
from drivers.record import RecordBackend
from drivers.registry import make
from drivers.dynamixel.rig import load_rig
from runtime.body.skeleton import load_body

JOINTS = (JointSpec("a", -1.0, 1.0, 2.0), JointSpec("b", 0.0, 2.0, 5.0), JointSpec("c", -0.5, 0.2, 1.0))


def test_record_backend_conforms() -> None:
    check_backend(lambda: make("record"), JOINTS)


def test_record_backend_conforms_on_the_canonical_skeleton() -> None:
    check_backend(RecordBackend, load_body().dofs, span_rad=0.2)


def test_dynamixel_backend_conforms_on_the_emulator() -> None:
    rig = on_a_busy_host(load_rig("upper_body_xl430"))
    with EmulatedBus([ServoSpec(j.servo_id, j.model.name) for j in rig.joints], baud=1_000_000) as bus:
        def safe(backend: object) -> bool:
            return not any(bus.state(i).torque_enabled for i in bus.ids)

        check_backend(lambda: DynamixelBackend(rig, port=bus.port, joint_space="rig"),
                      rig.specs, is_safe=safe)


class _Overshoots(RecordBackend):
    """A broken body: ignores the position limits."""

    def write(self, targets_rad: np.ndarray) -> None:
        if not np.all(np.isfinite(targets_rad)):
            raise ValueError("non-finite")
        step = np.array([j.max_velocity_rad_s for j in self.joints]) * self._dt_s
        self._position = np.clip(targets_rad, self._position - step, self._position + step)


class _TakesNaN(RecordBackend):
    def write(self, targets_rad: np.ndarray) -> None:
        if np.all(np.isfinite(targets_rad)):
            super().write(targets_rad)


class _Unsafe(RecordBackend):
    def close(self) -> None:
        if getattr(self, "closed", False):
            raise RuntimeError("closed twice")
        self.closed = True


class _Jumpy(RecordBackend):
    """Reads back a position ignoring the velocity limit."""

    def write(self, targets_rad: np.ndarray) -> None:
        if not np.all(np.isfinite(targets_rad)):
            raise ValueError("non-finite")
        self._position = np.clip(targets_rad, [j.min_rad for j in self.joints], [j.max_rad for j in self.joints])

    def read(self) -> JointState:
        return JointState(self._position.copy(), np.zeros_like(self._position), {})


class _Misreads(RecordBackend):
    """Reports each joint 15% closer to mid-range than it is: inside the limits, slow, but wrong."""

    def read(self) -> JointState:
        mid = np.array([(j.min_rad + j.max_rad) / 2 for j in self.joints])
        return JointState(mid + 0.85 * (self._position - mid), np.zeros_like(self._position), {})


class _Wanders(RecordBackend):
    """Settles 0.015 rad one way on odd openings and the other way on even ones: within tolerance
    each time, yet two runs of the same targets disagree by more than it."""

    openings = 0

    def open(self, joints: tuple[JointSpec, ...], n_agents: int, dt_s: float) -> None:
        super().open(joints, n_agents, dt_s)
        _Wanders.openings += 1
        self.offset = 0.015 if _Wanders.openings % 2 else -0.015

    def read(self) -> JointState:
        return JointState(self._position + self.offset, np.zeros_like(self._position), {})


@pytest.mark.parametrize("broken, finding", [(_Overshoots, "limits"), (_TakesNaN, "NaN"),
                                             (_Unsafe, "second close"), (_Jumpy, "velocity limit"),
                                             (_Misreads, "read-back"), (_Wanders, "repeat")])
def test_the_check_catches_a_broken_backend(broken: type, finding: str) -> None:
    with pytest.raises(ConformanceError, match=finding):
        check_backend(broken, JOINTS)


class _LateReads(RecordBackend):
    """A body that conforms, on a loaded host: it moves in wall-clock time at exactly its velocity
    limit, and each read takes 30 ms, sampling the position at the read's start and end in turn."""

    wall_clock = True
    read_s = 0.03

    def open(self, joints: tuple[JointSpec, ...], n_agents: int, dt_s: float) -> None:
        super().open(joints, n_agents, dt_s)
        self.lo, self.hi, self.vmax = limits(joints)
        self.target, self.at_s, self.reads = self._position.copy(), time.monotonic(), 0

    def _now(self) -> np.ndarray:
        step = self.vmax * (time.monotonic() - self.at_s)
        return self._position + np.clip(self.target - self._position, -step, step)

    def write(self, targets_rad: np.ndarray) -> None:
        if not np.all(np.isfinite(targets_rad)):
            raise ValueError("non-finite")
        self._position, self.at_s = self._now(), time.monotonic()
        self.target = np.clip(targets_rad, self.lo, self.hi)

    def read(self) -> JointState:
        self.reads += 1
        late = self.reads % 2 == 0
        time.sleep(self.read_s if late else 0.0)
        position = self._now()
        time.sleep(0.0 if late else self.read_s)
        return JointState(position, np.zeros_like(position), {})


def test_a_read_that_takes_long_is_not_taken_for_a_fast_joint() -> None:
    """Timing each position by the reads' ends alone makes this body look 0.03 s x 10 rad/s too fast."""
    check_backend(_LateReads, (JointSpec("a", -1.0, 1.0, 10.0), JointSpec("b", 0.0, 2.0, 8.0)))


def test_the_check_asks_whether_the_closed_body_is_safe() -> None:
    with pytest.raises(ConformanceError, match="not safe after close"):
        check_backend(RecordBackend, JOINTS, is_safe=lambda backend: False)
