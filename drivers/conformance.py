"""One conformance check for every backend, as Gymnasium's env_checker runs on every environment.

``check_backend(make, joints)`` opens fresh backends from ``make`` and drives them
through the Backend protocol only: what is written reads back within tolerance once
settled, targets beyond the limits are clamped, no measured joint moves faster than
its velocity limit, NaN is refused, close leaves the body safe and may be called
twice, and the same seeded targets give the same settled positions. It raises
``ConformanceError`` naming the property, the joint and the numbers.

A backend whose time moves by itself (``wall_clock = True``: servos) is paced at
``dt_s`` of wall-clock time per tick, never less after a late one (like the runtime's loop,
which skips missed ticks rather than bursting: writes in a burst move a body that rate-limits
in wall-clock time less per tick); others are stepped with ``advance(dt_s)``.
The check opens with one agent, since a rig is one body.

Speed is judged on what is known, whatever the host's load: a position was sampled some
time during the ``read`` that returned it, so a joint's movement is divided by the time from
the start of the read that first returned its previous value to the end of this one. A
slow or repeated (stale) read can only lengthen that span, never make a joint look fast.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from runtime.base.errors import AmbleError

from runtime.body.joints import JointSpec, limits

from .backend import Backend


class ConformanceError(AssertionError):
    """A backend broke one of the protocol's promises."""


def check_backend(make: Callable[[], Backend], joints: tuple[JointSpec, ...], *, dt_s: float = 0.01,
                  tolerance_rad: float = 0.02, seed: int = 0, span_rad: float = 0.4,
                  is_safe: Callable[[Backend], bool] | None = None) -> None:
    """Run every check on fresh backends from ``make`` (constructed, not opened), opened on ``joints``.

    tolerance_rad: how close a settled joint must come to its target (and how far past
    a limit or the velocity bound a measurement may stray: quantisation, jitter).
    span_rad: how far from mid-range the random targets go. is_safe(backend), when
    given, is asked after close (servos: torque off everywhere).
    """
    rng = np.random.default_rng(seed)
    targets = _random_targets(joints, rng, span_rad, 3)
    first = _run(make, joints, dt_s, tolerance_rad, is_safe, targets)
    again = _run(make, joints, dt_s, tolerance_rad, is_safe, targets)
    for k, (a, b) in enumerate(zip(first, again)):
        worst = _worst(np.abs(a - b) - tolerance_rad)
        if worst is not None:
            raise ConformanceError(f"repeat: settled positions for target set {k} differ between two runs with "
                                   f"seed {seed}: {joints[worst].name} {a[worst]:.4f} vs {b[worst]:.4f} rad")


def _worst(excess: np.ndarray) -> int | None:
    """The joint furthest past its bound (``excess`` > 0: by how much), or None when none is."""
    j = int(np.argmax(excess))
    return j if excess[j] > 0 else None


def _random_targets(joints: tuple[JointSpec, ...], rng: np.random.Generator, span_rad: float,
                    n: int) -> list[np.ndarray]:
    lo, hi, _ = limits(joints)
    mid = np.clip(0.0, lo, hi)
    return [np.clip(mid + rng.uniform(-span_rad, span_rad, len(joints)), lo, hi) for _ in range(n)]


def _run(make: Callable[[], Backend], joints: tuple[JointSpec, ...], dt_s: float, tolerance_rad: float,
         is_safe: Callable[[Backend], bool] | None, targets: list[np.ndarray]) -> list[np.ndarray]:
    backend = make()
    driver = _Driver(backend, joints, dt_s, tolerance_rad)
    try:
        backend.open(joints, 1, dt_s)
        driver.start()
        settled = [driver.settle(t) for t in targets]
        driver.check_read_back(settled, targets)
        driver.check_limits()
        driver.check_nan()
    finally:
        backend.close()
    try:
        backend.close()
    except Exception as exc:  # noqa: BLE001 -- any failure here is the finding
        raise ConformanceError(f"close: a second close raised {exc!r}") from exc
    if is_safe is not None and not is_safe(backend):
        raise ConformanceError("close: the body is not safe after close (is_safe returned False)")
    return settled


class _Driver:
    """Writes, paces and reads one opened backend, checking every read against the limits."""

    def __init__(self, backend: Backend, joints: tuple[JointSpec, ...], dt_s: float, tolerance_rad: float) -> None:
        self.backend, self.joints, self.dt_s, self.tol = backend, joints, dt_s, tolerance_rad
        self.wall_clock = backend.wall_clock
        self.lo, self.hi, self.vmax = limits(joints)
        self.last = np.zeros(len(joints))
        self.since_s = np.zeros(len(joints))  # per joint: start of the read that first returned ``last``
        self.virtual_s = 0.0  # time advanced, for backends that do not follow the wall clock

    def start(self) -> None:
        before_s = self._now()
        measured = self.backend.read()
        self._check_state(measured.position_rad)
        self.last, self.since_s[:] = measured.position_rad[0].copy(), before_s

    def _now(self) -> float:
        return time.monotonic() if self.wall_clock else self.virtual_s

    def tick(self, target_rad: np.ndarray) -> np.ndarray:
        """Write, let dt_s pass, read; checks limits and velocity. Returns positions (n_joints,)."""
        started_s = time.monotonic()
        self.backend.write(target_rad[None])
        if self.wall_clock:  # dt_s from write to write at the least: a late tick is not caught up in a burst
            time.sleep(max(started_s + self.dt_s - time.monotonic(), 0.0))
        else:
            self.backend.advance(self.dt_s)
            self.virtual_s += self.dt_s
        before_s = self._now()
        position = self.backend.read().position_rad
        self._check_state(position)
        elapsed = np.maximum(self._now() - self.since_s, self.dt_s)  # (n_joints,) s: see the module docstring
        moved = np.abs(position[0] - self.last)
        bound = self.vmax * elapsed + self.tol
        j = _worst(moved - bound)
        if j is not None:
            raise ConformanceError(f"velocity limit: {self.joints[j].name} moved {moved[j]:.4f} rad in "
                                   f"{elapsed[j]:.4f} s, more than {self.vmax[j]:g} rad/s allows")
        changed = position[0] != self.last
        self.since_s[changed] = before_s
        self.last = position[0].copy()
        return position[0]

    def _check_state(self, position: np.ndarray) -> None:
        if position.shape != (1, len(self.joints)):
            raise ConformanceError(f"read: expected positions of shape (1, {len(self.joints)}), got {position.shape}")
        j = _worst(np.maximum(self.lo - position[0], position[0] - self.hi) - self.tol)
        if j is not None:
            raise ConformanceError(f"limits: {self.joints[j].name} measured at {position[0, j]:.4f} rad, outside "
                                   f"{self.lo[j]:g}..{self.hi[j]:g}")

    def settle(self, target_rad: np.ndarray) -> np.ndarray:
        """Hold a target until every joint is within tolerance of where the limits put it, or time runs out."""
        reachable = np.clip(target_rad, self.lo, self.hi)
        distance = np.abs(reachable - self.last)
        n_ticks = int(math.ceil(float(np.max(distance / self.vmax)) / self.dt_s)) + int(math.ceil(1.0 / self.dt_s))
        position = self.last
        for _ in range(n_ticks):
            position = self.tick(target_rad)
            if np.all(np.abs(position - reachable) <= self.tol / 2):
                break
        for _ in range(int(math.ceil(0.1 / self.dt_s))):  # a little longer: settled means it stays
            position = self.tick(target_rad)
        return position

    def check_read_back(self, settled: list[np.ndarray], targets: list[np.ndarray]) -> None:
        for position, target in zip(settled, targets):
            j = _worst(np.abs(position - target) - self.tol)
            if j is not None:
                raise ConformanceError(f"read-back: {self.joints[j].name} settled at {position[j]:.4f} rad, "
                                       f"target {target[j]:.4f} (tolerance {self.tol:g})")

    def check_limits(self) -> None:
        """Targets past both limits (alternating per joint) settle on the limits, never beyond."""
        for sign in (1.0, -1.0):
            up = np.where(np.arange(len(self.joints)) % 2 == 0, sign, -sign)
            beyond = np.where(up > 0, self.hi + 1.0, self.lo - 1.0)
            position = self.settle(beyond)
            limit = np.where(up > 0, self.hi, self.lo)
            j = _worst(np.abs(position - limit) - self.tol)
            if j is not None:
                raise ConformanceError(f"limits: {self.joints[j].name} given {beyond[j]:g} rad settled at "
                                       f"{position[j]:.4f}, expected the limit {limit[j]:g}")

    def check_nan(self) -> None:
        before = self.last.copy()
        for bad in (np.nan, np.inf):
            target = before.copy()
            target[len(target) // 2] = bad
            try:
                self.backend.write(target[None])
            except (ValueError, AmbleError):
                continue
            raise ConformanceError(f"NaN: writing {bad} for {self.joints[len(target) // 2].name} was accepted")
        position = self.backend.read().position_rad[0]
        if np.any(np.abs(position - before) > self.tol):
            raise ConformanceError("NaN: the body moved after a refused write")
