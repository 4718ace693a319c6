"""Walking styles (paper §4.2.3): gait numbers and the 11 upper-body style curves.

Each style file in ``configs/styles/`` holds gait parameters, a posture and, per style
DOF, the parameters of ``R(t) = A * sin(a t + b)^p + B`` (signed power). An agent's
style is the barycenter of the style files weighted by its emotions
(``AgentModel.style_weights``), computed for all agents at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from runtime.base import config
from runtime.behaviour.agent import STYLES
from .skeleton import sine

GAIT = ("cadence_hz", "step_length_m", "lift_m", "lift_at", "knee_bend", "pelvis_yaw_rad", "pelvis_roll_rad")
POSTURE = ("neck_pitch_rad", "head_pitch_rad")
STYLE_DOFS = ("elbow_pitch", "shoulder_pitch", "shoulder_roll", "clavicle_roll", "clavicle_yaw",
              "upper_spine_roll", "upper_spine_pitch", "upper_spine_yaw",
              "lower_spine_roll", "lower_spine_pitch", "lower_spine_yaw")
CURVE = ("A", "a", "b", "p", "B")
CURVE_RANGES = {"A": (-2.0, 2.0), "a": (-20.0, 20.0), "b": (-7.0, 7.0), "p": (0.1, 9.0), "B": (-2.0, 2.0)}
ARM_DOFS = STYLE_DOFS[:5]  # left and right, phase-shifted by pi


@dataclass(frozen=True)
class Styles:
    """Style files stacked: gait (n_styles, len(GAIT)), posture (n_styles, 2), curves (n_styles, 11, 5) in
    GAIT, POSTURE, STYLE_DOFS and CURVE order; ``names`` the styles (STYLES first, then those presets name)."""

    gait: np.ndarray
    posture: np.ndarray
    curves: np.ndarray
    names: tuple[str, ...] = ()

    def blend(self, weights: np.ndarray) -> Styles:
        """Per-agent styles from barycentric weights (n_agents, n_styles), in one product."""
        mixed = weights @ self._flat
        g, p = self.gait.shape[1], self.posture.shape[1]
        return Styles(mixed[:, :g], mixed[:, g: g + p], mixed[:, g + p:].reshape(len(weights), *self.curves.shape[1:]))

    @cached_property
    def both_sides(self) -> np.ndarray:
        """(n, 16, 5): the 11 style curves, then the arm curves again for the right side (shifted by pi)."""
        return np.concatenate([self.curves, self.curves[:, : len(ARM_DOFS)]], axis=1)

    @cached_property
    def _flat(self) -> np.ndarray:
        """(n_styles, all numbers): gait, posture and curves side by side."""
        return np.hstack([self.gait, self.posture, self.curves.reshape(len(self.curves), -1)])


def curve(curves: np.ndarray, t: np.ndarray, shift_rad: float | np.ndarray = 0.0,
          amplitude: np.ndarray | None = None) -> np.ndarray:
    """R(t) for every style DOF: curves (n, k, 5), t (n,) -> (n, k) radians; shift_rad: scalar or (k,);
    amplitude (n,): scales each agent's A (the swinging part; B, the held part, stays)."""
    A, a, b, p, B = curves.transpose(2, 0, 1)
    s = sine(a * t[:, None] + b + shift_rad)
    if amplitude is not None:
        A = A * amplitude[:, None]
    return A * np.copysign(np.abs(s) ** p, s) + B


def load_style(name_or_path: str | Path) -> Styles:
    """One style file (a name in configs/styles/ or a path) as Styles of one row; ConfigError names a missing
    file, key or bad number."""
    root = config.load(config.resolve("styles", name_or_path))
    root.mapping(allowed=("gait", "posture", "dofs"))
    root["gait"].mapping(allowed=GAIT)
    gait = [root["gait"][k].number(0.0, lo_open=k in ("cadence_hz", "step_length_m")) for k in GAIT]
    root["posture"].mapping(allowed=POSTURE)
    posture = [root["posture"][k].number(-1.5, 1.5) for k in POSTURE]
    dofs = root["dofs"]
    dofs.mapping(allowed=STYLE_DOFS)
    rows = []
    for dof in STYLE_DOFS:
        node = dofs[dof]
        node.mapping(allowed=CURVE)
        rows.append([node[k].number(*CURVE_RANGES[k]) for k in CURVE])
    return Styles(np.array([gait]), np.array([posture]), np.array([rows]), (Path(name_or_path).stem,))


def style_files(extra: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The style files a run stacks, in order: STYLES, then each of ``extra`` (names or paths) once."""
    return tuple(dict.fromkeys(STYLES + tuple(extra)))


def load_styles(extra: tuple[str, ...] = ()) -> Styles:
    """Every style of STYLES (configs/styles/NAME.yaml, an overlay's first), then the ``extra`` styles that
    presets name (a name or a path), stacked in ``style_files`` order. A style given by path is named by
    its file's name (``out/styles/brisk.yaml``: ``brisk``) unless another style has that name."""
    files = style_files(extra)
    styles = [load_style(name) for name in files]
    stems = [Path(f).stem for f in files]
    names = tuple(stem if stems.count(stem) == 1 else f for f, stem in zip(files, stems))
    return Styles(np.concatenate([s.gait for s in styles]), np.concatenate([s.posture for s in styles]),
                  np.concatenate([s.curves for s in styles]), names)
