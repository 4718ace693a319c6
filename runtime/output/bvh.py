"""BVH export (``amble run --bvh PATH``): the motion of one agent for animation tools.

The hierarchy is the skeleton's; every joint gets three rotation channels in its own
DOF order (a missing DOF is a constant 0), the root also three position channels, and
the frame time is the tick period. BVH is Y-up: amble's x forward, y left, z up become
BVH Z, X, Y (a cyclic relabelling, so rotations keep their sense). Lengths in cm.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from runtime.base.errors import InputError
from runtime.body.skeleton import Skeleton

_BVH_AXIS = "ZXY"  # amble axis 0 (x), 1 (y), 2 (z) -> BVH channel letter
_CM = 100.0


def _to_bvh(v: np.ndarray) -> np.ndarray:
    """amble (x, y, z) -> BVH (X, Y, Z) = (y, z, x)."""
    return np.stack([v[..., 1], v[..., 2], v[..., 0]], axis=-1)


def write_bvh(path: str | Path, skeleton: Skeleton, q_rad: np.ndarray, root_m: np.ndarray,
              heading_rad: np.ndarray, frame_time_s: float) -> None:
    """q_rad: (T, n_dofs); root_m: (T, 3); heading_rad: (T,) for one agent."""
    children: dict[int, list[int]] = {i: [] for i in range(len(skeleton.joints))}
    for i, j in enumerate(skeleton.joints):
        if j.parent >= 0:
            children[j.parent].append(i)
    leaf_site = {j: off for j, off in skeleton.sites.values()}
    orders = [list(j.axes) + [a for a in range(3) if a not in j.axes] for j in skeleton.joints]
    lines = ["HIERARCHY"]
    visited: list[int] = []  # the motion columns must follow the hierarchy's depth-first order

    def emit(i: int, depth: int) -> None:
        visited.append(i)
        joint, pad = skeleton.joints[i], "  " * depth
        channels = " ".join(f"{_BVH_AXIS[a]}rotation" for a in orders[i])
        if joint.parent < 0:
            lines.append(f"ROOT {joint.name}")
            channels = f"6 Xposition Yposition Zposition {channels}"
        else:
            lines.append(f"{pad}JOINT {joint.name}")
            channels = f"3 {channels}"
        offset = _to_bvh(joint.offset_m) * _CM
        lines.extend([f"{pad}{{", f"{pad}  OFFSET {offset[0]:.4f} {offset[1]:.4f} {offset[2]:.4f}",
                      f"{pad}  CHANNELS {channels}"])
        for c in children[i]:
            emit(c, depth + 1)
        if not children[i]:
            end = _to_bvh(leaf_site.get(i, np.zeros(3))) * _CM
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {end[0]:.4f} {end[1]:.4f} {end[2]:.4f}",
                          f"{pad}  }}"])
        lines.append(f"{pad}}}")

    emit(0, 0)
    frames = len(q_rad)
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time_s:.6f}"]
    columns = [_to_bvh(root_m) * _CM]
    for i in visited:
        joint = skeleton.joints[i]
        angles = np.zeros((frames, 3))
        for k, (d, sign) in enumerate(zip(joint.dofs, joint.signs)):
            angles[:, k] = sign * q_rad[:, d]
        if joint.parent < 0:  # the heading: a yaw composed before the pelvis, whose first DOF is yaw (load_body)
            angles[:, 0] += heading_rad
        columns.append(np.degrees(angles))
    data = np.hstack(columns)
    lines += [" ".join(f"{v:.4f}" for v in row) for row in data]
    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write the BVH file {path}: {exc.strerror or exc}") from None
