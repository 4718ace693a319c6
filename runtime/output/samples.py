"""Joint samples of a run (``--joints PATH.npz``, docs/architecture.md): targets and, where measured, positions.

Arrays: ``times`` (T,) s, ``joint_names`` (J,), ``targets_rad`` (T, n_agents, J),
``measured_rad`` (T, n_agents, M) with ``measured_names`` (M,) when the backend measures
(a servo rig measures its own joints, not the canonical ones), and the walking root:
``root_m`` (T, n_agents, 3) and ``heading_rad`` (T, n_agents).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from runtime.base.errors import InputError


class JointRecorder:
    """Keeps every tick's joint samples in memory; ``arrays`` stacks them, ``save`` writes the npz."""

    def __init__(self, path: str | Path | None, joint_names: tuple[str, ...],
                 measured_names: tuple[str, ...] = ()) -> None:
        """``path`` None: keep the samples in memory only (for --bvh and --plot)."""
        self.path = Path(path) if path is not None else None
        if self.path is not None and self.path.suffix != ".npz":
            raise InputError(f"--joints {self.path}: the joint samples file must end in .npz")
        self.joint_names, self.measured_names = joint_names, measured_names
        self._times: list[float] = []
        self._targets: list[np.ndarray] = []
        self._measured: list[np.ndarray] = []
        self._root: list[np.ndarray] = []
        self._heading: list[np.ndarray] = []

    def append(self, t_s: float, targets_rad: np.ndarray, measured_rad: np.ndarray | None,
               root_m: np.ndarray, heading_rad: np.ndarray) -> None:
        self._times.append(t_s)
        self._root.append(np.array(root_m, dtype=float))  # float64: float32 steps 60 um 700 m out, a slip at 100 Hz
        self._heading.append(np.array(heading_rad, dtype=np.float32))
        self._targets.append(np.array(targets_rad, dtype=np.float32))
        if measured_rad is not None:
            self._measured.append(np.array(measured_rad, dtype=np.float32))

    @staticmethod
    def bytes_needed(n_ticks: int, n_agents: int, n_joints: int, n_measured: int = 0) -> int:
        """Memory the samples of a run take at their peak, when ``arrays`` stacks them beside the kept ticks:
        twice float32 targets, measured and heading and float64 root, per tick and agent."""
        return 2 * n_ticks * n_agents * (4 * (n_joints + n_measured + 1) + 8 * 3)

    def __len__(self) -> int:
        """Ticks recorded in full (a run interrupted within ``append`` leaves one partly recorded)."""
        lengths = [len(self._times), len(self._targets), len(self._root), len(self._heading)]
        return min(lengths + [len(self._measured)] if self._measured else lengths)

    def arrays(self) -> dict[str, np.ndarray]:
        """The samples recorded in full as arrays (docs/architecture.md); at least one tick must be recorded."""
        n = len(self)
        out = {"times": np.array(self._times[:n]), "joint_names": np.array(self.joint_names, dtype=str),
               "targets_rad": np.stack(self._targets[:n]), "root_m": np.stack(self._root[:n]),
               "heading_rad": np.stack(self._heading[:n])}
        if self._measured:
            out["measured_rad"] = np.stack(self._measured[:n])
            out["measured_names"] = np.array(self.measured_names, dtype=str)
        return out

    def save(self, arrays: dict[str, np.ndarray]) -> None:
        """Write ``arrays()`` (already made by the caller: they are large) to the npz path."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(self.path, **arrays)
        except OSError as exc:
            raise InputError(f"cannot write joint samples to {self.path}: {exc.strerror or exc}") from None
