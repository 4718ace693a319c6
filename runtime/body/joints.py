"""The joint description every body shares: names, position limits and velocity limits.

The skeleton describes its DOFs with ``JointSpec``; every backend (``drivers/``) drives
joints described the same way and passes its targets through ``safe_targets`` before
they reach a motor or a simulator. It lives in the body layer so that the drivers
import it and the body imports nothing from the drivers (docs/architecture.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np


@dataclass(frozen=True)
class JointSpec:
    name: str
    min_rad: float
    max_rad: float
    max_velocity_rad_s: float  # safety: no target may move the joint faster than this


@lru_cache(maxsize=32)
def limits(joints: tuple[JointSpec, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per joint: min_rad, max_rad, max_velocity_rad_s as (n_joints,) arrays (read-only, built once)."""
    out = (np.array([j.min_rad for j in joints], dtype=float), np.array([j.max_rad for j in joints], dtype=float),
           np.array([j.max_velocity_rad_s for j in joints], dtype=float))
    for a in out:
        a.flags.writeable = False  # shared by every caller
    return out


def safe_targets(targets_rad: np.ndarray, previous_rad: np.ndarray, joints: tuple[JointSpec, ...],
                 dt_s: float) -> np.ndarray:
    """Targets clamped to position limits and to what the velocity limits allow in dt_s.

    targets_rad, previous_rad: (n_agents, n_joints). Raises ValueError on NaN or inf,
    since a non-finite target means the computation above is broken.
    """
    if not np.all(np.isfinite(targets_rad)):
        bad = sorted({joints[j].name for j in np.argwhere(~np.isfinite(targets_rad))[:, 1]})
        raise ValueError(f"non-finite joint targets refused for: {', '.join(bad)}")
    lo, hi, vmax = limits(joints)
    step = vmax * dt_s
    return np.clip(np.clip(targets_rad, previous_rad - step, previous_rad + step), lo, hi)
