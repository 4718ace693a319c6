"""Walking (paper §4.2.1-4.2.3): gait phase, root motion, leg IK and the upper-body style.

One gait phase t in [-1, 1) per agent synchronises everything: t = 0 the left foot
lands, t = +-1 the right. The stance foot stays where it landed; the pelvis moves
forward one step length per step, so the stance foot cannot slide; the swing foot
travels from where it lifted off to one step ahead of the stance foot, peaking at the
style's lift height at the style's key position (Figure 6). Leg angles come from
two-bone IK with the feet kept flat. The upper body follows the style curves; the
lower N - i spine joints counter-rotate the pelvis, so nothing above joint i turns
with the hips.
"""

from __future__ import annotations

import numpy as np

from .ik import two_bone
from .skeleton import Skeleton, cos_sin, fractional, joint_angles, local_rotation, rotation, sine
from .style import ARM_DOFS, GAIT, STYLE_DOFS, Styles, curve

_LEGS = ("l", "r")


class Walk:
    """Gait state of n agents: phase, root position and heading, foot positions."""

    def __init__(self, skeleton: Skeleton, n_agents: int, start_m: np.ndarray | None = None,
                 heading_rad: np.ndarray | None = None) -> None:
        self.sk = skeleton
        self.phase = np.zeros(n_agents)  # t in [-1, 1); starts with the left foot landing
        self.heading_rad = np.zeros(n_agents) if heading_rad is None else np.asarray(heading_rad, float)
        start = np.zeros((n_agents, 2)) if start_m is None else np.asarray(start_m, float)[:, :2]
        self.root_xy = start.copy()
        hip = skeleton.joints[skeleton.joint("l_hip")].offset_m
        knee = skeleton.joints[skeleton.joint("l_knee")].offset_m
        ankle = skeleton.joints[skeleton.joint("l_ankle")].offset_m
        self.hip_y_m = hip[1]
        self.thigh_m, self.shank_m = float(np.linalg.norm(knee)), float(np.linalg.norm(ankle))
        self.ankle_height_m = -skeleton.sites["l_heel"][1][2]
        self.feet = np.zeros((n_agents, 2, 2))  # world xy of the left and right ankle, placed at the first step
        self.liftoff = self.feet.copy()
        self._placed = False
        self.lift_z = np.zeros((n_agents, 2))
        self.root_z = np.full(n_agents, skeleton.standing_height_m)
        self.root_m = np.column_stack([self.root_xy, self.root_z])  # the pelvis in the world, (n, 3)
        self._rows = np.arange(n_agents)
        self._gait_cols = [GAIT.index(g) for g in ("cadence_hz", "step_length_m", "lift_m", "lift_at", "knee_bend")]
        self._d = {name: skeleton.dof(name) for name in skeleton.names}
        self._hips = [skeleton.joint(f"{s}_hip") for s in _LEGS]
        self._knees = [skeleton.joint(f"{s}_knee") for s in _LEGS]
        self._ankles = [skeleton.joint(f"{s}_ankle") for s in _LEGS]
        # Index arrays so that pose() fills each group of targets with one assignment.
        pelvis = skeleton.joints[0]
        self._pelvis_dofs = list(pelvis.dofs)
        self._sway_dofs = [self._d["pelvis_yaw"], self._d["pelvis_roll"]]
        self._sway_cols = [GAIT.index("pelvis_yaw_rad"), GAIT.index("pelvis_roll_rad")]
        self._posture_dofs = [self._d["neck_pitch"], self._d["head_pitch"]]  # in POSTURE order
        # The style curves are evaluated for the 11 style DOFs (left side) and then the arm DOFs again
        # shifted by pi (the right side): columns [0, 11) and [11, 16) of one (n, 16) evaluation.
        n_style, n_arm = len(STYLE_DOFS), len(ARM_DOFS)
        self._shift = np.r_[np.zeros(n_style), np.full(n_arm, np.pi)]
        arm = [name.split("_") for name in ARM_DOFS]
        upper = {a: skeleton.dof_indices(skeleton.upper_spine, a) for a in ("roll", "pitch", "yaw")}
        self._style_dofs = np.concatenate([[self._d[f"{side}_{joint}_{dof}"] for side in "lr" for joint, dof in arm],
                                           *upper.values()])
        self._style_cols = np.concatenate([np.arange(n_arm), n_style + np.arange(n_arm)]
                                          + [np.full(len(dofs), STYLE_DOFS.index(f"upper_spine_{a}"))
                                             for a, dofs in upper.items()])
        # the upper i joints share their group's style rotation evenly
        self._style_scale = np.concatenate([np.ones(2 * n_arm)] + [np.full(len(dofs), 1.0 / len(dofs))
                                                                     for dofs in upper.values()])
        first = skeleton.joints[skeleton.lower_spine[0]]
        self._lower_dofs = np.array([skeleton.joints[j].dofs for j in skeleton.lower_spine])  # (m, dofs per joint)
        self._lower_cols = [STYLE_DOFS.index("lower_spine_" + skeleton.dofs[k].name.rsplit("_", 1)[1])
                            for k in first.dofs]  # the style's lower-spine rotation in this joint's DOF order
        self._share_as_pelvis = (first.axes, first.signs) == (pelvis.axes, pelvis.signs)
        self._limits = {j: (skeleton.lower_rad[list(skeleton.joints[j].dofs)],
                            skeleton.upper_rad[list(skeleton.joints[j].dofs)])
                        for j in (self._hips[0], self._knees[0], self._ankles[0], skeleton.lower_spine[0])}
        self._leg_dofs = [d for side in range(2) for j in (self._hips[side], self._knees[side], self._ankles[side])
                          for d in skeleton.joints[j].dofs]
        # M R M with M = diag(1, -1, 1) for the right-leg half of a (2n, 3, 3) stack, as a sign mask.
        self._mirror_signs = np.ones((2 * n_agents, 3, 3))
        self._mirror_signs[n_agents:] = np.outer([1.0, -1.0, 1.0], [1.0, -1.0, 1.0])
        self._hip_offsets = np.repeat([skeleton.joints[j].offset_m for j in self._hips], n_agents, axis=0)  # (2n, 3)

    def advance(self, dt_s: float, style: Styles) -> None:
        """Move the gait on by dt_s with each agent's blended style."""
        cadence, step, lift_m, lift_at, knee_bend = (style.gait[:, k] for k in self._gait_cols)
        c, s = cos_sin(self.heading_rad)
        fwd, side = np.array([c, s]).T, np.array([-s, c]).T  # the heading and its left
        if not self._placed:  # left foot landing half a step ahead, right foot half a step behind
            half = fwd * (step / 2)[:, None]
            self.feet = np.stack([self.root_xy + half + side * self.hip_y_m, self.root_xy - half - side * self.hip_y_m],
                                 axis=1)
            self.liftoff = self.feet.copy()
            self._placed = True
        old = self.phase
        new = old + cadence * dt_s
        left_lands = (old < 0) & (new >= 0)
        right_lands = new >= 1.0
        new[right_lands] -= 2.0
        # The foot that lands becomes stance; the other one lifts off from where it stands.
        self.liftoff[left_lands, 1] = self.feet[left_lands, 1]
        self.liftoff[right_lands, 0] = self.feet[right_lands, 0]
        self.phase = new
        self.root_xy = self.root_xy + fwd * (step * cadence * dt_s)[:, None]
        stance = (new < 0).astype(int)  # 0: left stance, 1: right
        swing = 1 - stance
        rows = self._rows
        u = new - np.floor(new)          # progress through this step, [0, 1)
        stance_xy = self.feet[rows, stance]
        # one step ahead of the stance foot, across to the swing foot's side (its left for the left foot)
        landing = stance_xy + fwd * step[:, None] + side * ((2 * self.hip_y_m) * (2 * stance - 1))[:, None]
        ease = (u * u * (3 - 2 * u))[:, None]  # zero speed at lift-off and at landing
        start = self.liftoff[rows, swing]
        self.feet[rows, swing] = start + (landing - start) * ease
        key = np.minimum(np.maximum(lift_at, 0.05), 0.95)
        rise = np.where(u < key, u / key, (1 - u) / (1 - key))
        self.lift_z[rows, swing] = lift_m * sine(0.5 * np.pi * rise) ** 2
        self.lift_z[rows, stance] = 0.0
        leg_m = (self.thigh_m + self.shank_m) * (1 - knee_bend)
        along = np.einsum("ni,ni->n", self.root_xy - stance_xy, fwd)
        self.root_z = self.ankle_height_m + np.sqrt(np.maximum(leg_m ** 2 - along ** 2, 0.25 * leg_m ** 2))
        self.root_m = np.concatenate([self.root_xy, self.root_z[:, None]], axis=1)

    def ankles_m(self) -> np.ndarray:
        """Ankle goals (n, 2, 3) world: the feet on the ground, the swing foot lifted."""
        return np.concatenate([self.feet, (self.ankle_height_m + self.lift_z)[..., None]], axis=2)

    def pose(self, style: Styles) -> np.ndarray:
        """Joint targets (n, n_dofs) of walking with each agent's blended style."""
        sk, t = self.sk, self.phase
        n = len(t)
        q = np.zeros((n, len(sk.dofs)))
        q[:, self._sway_dofs] = style.gait[:, self._sway_cols] * sine(np.pi * t)[:, None]
        curves = curve(style.both_sides, t, self._shift)
        q[:, self._style_dofs] = curves[:, self._style_cols] * self._style_scale
        share = curves[:, self._lower_cols] / len(sk.lower_spine)  # each lower spine joint's part of the style
        # The pelvis's rotation in the heading frame and in the world (its yaw comes first, so the heading adds
        # to it) and, when the lower spine turns about the same axes (the default body), its style share: one call.
        angles = q[:, self._pelvis_dofs]
        angles = np.concatenate([angles, angles, share] if self._share_as_pelvis else [angles, angles])
        angles[n: 2 * n, 0] += self.heading_rad
        rotations = rotation(sk.joints[0], angles)
        pelvis, world = rotations[:n], rotations[n: 2 * n]
        self._legs(q, pelvis, world)
        shared = rotations[2 * n:] if self._share_as_pelvis else rotation(sk.joints[sk.lower_spine[0]], share)
        self._counter_rotate(q, shared, pelvis)
        q[:, self._posture_dofs] = style.posture
        return q

    def counter_rotate(self, q: np.ndarray, style_roll_pitch_yaw: np.ndarray) -> None:
        """Set the lower spine in q (n, n_dofs) from q's pelvis DOFs and the group's style rotation
        (n, 3: roll, pitch, yaw in total, spread evenly over the m = N - i joints)."""
        lower = self.sk.lower_spine
        order = [("roll", "pitch", "yaw").index(STYLE_DOFS[c].rsplit("_", 1)[1]) for c in self._lower_cols]
        shared = rotation(self.sk.joints[lower[0]], style_roll_pitch_yaw[:, order] / len(lower))
        self._counter_rotate(q, shared, local_rotation(self.sk.joints[0], q))

    def _counter_rotate(self, q: np.ndarray, shared: np.ndarray, pelvis: np.ndarray) -> None:
        """counter_rotate with each lower joint's share of the style rotation (n, 3, 3) and the
        pelvis's local rotation (n, 3, 3) already computed."""
        lower = self.sk.lower_spine
        counter = fractional(np.swapaxes(pelvis, 1, 2), 1.0 / len(lower))
        angles = joint_angles(self.sk.joints[lower[0]], counter @ shared, *self._limits[lower[0]])
        q[:, self._lower_dofs] = angles[:, None, :]  # every lower joint has the same DOFs and limits

    def _legs(self, q: np.ndarray, pelvis: np.ndarray, world: np.ndarray) -> None:
        """Two-bone IK for both legs at once, in the pelvis frame, stacked (2n): the right leg is
        solved as the mirror image of a left one (M R M with M = diag(1, -1, 1) turns a right
        joint's rotation into the left joint's with the same angles); feet flat along the heading.
        pelvis, world: the pelvis's rotation (n, 3, 3) in the heading frame and in the world."""
        sk, n = self.sk, len(self.phase)
        hip, knee, ankle = (sk.joints[j[0]] for j in (self._hips, self._knees, self._ankles))
        ankles = self.ankles_m() - self.root_m[:, None, :]
        # world -> pelvis frame (world^T v), both legs stacked side-major: (2n, 3)
        goals = np.einsum("nji,snj->sni", world, ankles.transpose(1, 0, 2)).reshape(2 * n, 3)
        fwd = pelvis[:, 0]  # the heading in the pelvis frame: world^T R_z(heading) e_x = pelvis^T e_x
        thigh, flex = two_bone(self._hip_offsets, goals, np.concatenate([fwd, fwd]), self.thigh_m, self.shank_m,
                               bend=-1.0)  # knees forward
        hip_q = joint_angles(hip, thigh * self._mirror_signs, *self._limits[self._hips[0]])
        knee_lo, knee_hi = self._limits[self._knees[0]]
        knee_q = np.minimum(np.maximum(flex, knee_lo[0]), knee_hi[0])
        # shank = thigh @ R_y(knee angle): the knee bends about y on both sides; only columns x and z change.
        kc, ks = cos_sin(knee.signs[0] * knee_q[:, None])
        shank = thigh.copy()
        shank[:, :, 0] = thigh[:, :, 0] * kc - thigh[:, :, 2] * ks
        shank[:, :, 2] = thigh[:, :, 0] * ks + thigh[:, :, 2] * kc
        # The flat foot in the pelvis frame is pelvis^T, so the ankle's local rotation is (pelvis @ shank)^T.
        ankle_local = np.swapaxes((pelvis @ shank.reshape(2, n, 3, 3)).reshape(2 * n, 3, 3), 1, 2)
        ankle_q = joint_angles(ankle, ankle_local * self._mirror_signs, *self._limits[self._ankles[0]])
        legs = np.concatenate([hip_q, knee_q[:, None], ankle_q], axis=1)  # (2n, leg DOFs), side-major
        q[:, self._leg_dofs] = legs.reshape(2, n, -1).transpose(1, 0, 2).reshape(n, -1)
