"""The ``sim`` backend: n puppets in one pybullet world, behind the same Backend protocol as the servo rig.

Where it sits in the tick: ``Animation.pose`` -> ``set_root`` (the walk's root motion)
-> ``write`` (targets) -> ``advance`` (physics) -> ``read`` (measured joints).

The body is a ``sim.puppet.Puppet``: by default the reduced body
(``configs/bodies/puppet_reduced.yaml``: 46 DOFs, the canonical 17-joint spine in three
joints), or the full 88-DOF canonical skeleton (``body="puppet"``). Like a servo rig, it
takes the runtime's canonical targets and maps them onto its own joints (``JointMap``:
each body joint = the sum of the canonical joints it stands for); ``joints`` and ``read``
are the body's own. pybullet's step costs about the square of the number of motors, so
the reduced body steps about four times as fast (``bench/bench_sim.py``).

Each puppet is the URDF of ``sim.urdf`` on a fixed base: a dynamic floating base
would fall, so the base is moved kinematically along the walk's root motion
(``resetBasePositionAndOrientation``, eased across the physics steps of a tick) and
the joints are driven by pybullet's POSITION_CONTROL motors. pybullet ignores
``maxVelocity`` in ``setJointMotorControlArray`` and in the URDF, so each joint's force
and velocity limit are set once with ``setJointMotorControl2`` at open; each physics
step then sends only targets (eased from the last tick's to this tick's) with the
Array call. The control period must be a whole number of physics steps, checked at
open. After every tick the stance foot (the lower one) is located in the simulator and
its sliding is measured: ``slip()`` and ``status()`` report it.

A crowd far from the camera may be posed kinematically (``physical=N``, ``amble run --physical N``:
only agents 0 .. N - 1 are simulated). A kinematic pedestrian has no puppet in the physics
world: each of its segments' shapes is a body with no joints and no mass, put each tick where
``Skeleton.fk`` of its targets puts that segment's link; ``read`` gives its targets back, its feet
count in no slip, and ``status()`` says which pedestrians are physical. Measured
(``bench/bench_sim.py``): a puppet multibody with its motors off would still cost the step a
quarter of a driven one, for its free joints; these bodies cost it next to nothing.

``set_root`` is this backend's one addition to the Backend protocol: the loop calls it,
when a backend has it, with ``Animation.root()`` before ``write``. Many puppets (one per
agent) share one world and pass through each other. DIRECT mode (headless) unless
``gui=True``, which needs a display.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import math
import os
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from drivers.backend import JointState
from runtime.body.joints import JointMap, JointSpec, limits, safe_targets
from runtime.base.errors import AmbleError
from runtime.body.skeleton import Skeleton, euler, wrap_angle

from .puppet import Puppet, load_puppet
from .scene import Scene, build, load_scene
from .urdf import Physique, primitives, puppet_urdf, rpy

_log = logging.getLogger("amble.sim")
_SHAPES_PER_BODY = 16      # the most shapes pybullet keeps of one visual shape array (sim/scene.py)
_STANCE_SETTLE_S = 1.0     # slip is not counted while the puppets catch up with their first pose
_STANCE_FOOT_M = 0.03      # a foot this close to the ground (sole height) can be the stance foot
_PUT_M = 0.5               # a pelvis this far from the last tick's is put there (a crowd's newcomer), not walked


@contextlib.contextmanager
def _quiet(fds: tuple[int, ...] = (1,)) -> Iterator[None]:
    """Silence what C code writes to these file descriptors (default stdout) meanwhile."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    try:
        with open(os.devnull, "wb") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # C's buffered output goes to /dev/null too, not out at exit
        for fd, copy in zip(fds, saved):
            os.dup2(copy, fd)
            os.close(copy)


@dataclass(frozen=True)
class Slip:
    """Horizontal sliding of the stance foot, measured in the simulator over ``stance_s`` of stance."""

    mean_m_s: float   # total slide / total stance time
    p95_m_s: float    # 95th percentile of per-tick sliding speed
    stance_s: float   # summed over agents
    walking_m_s: float  # mean root speed over the same ticks, for scale


class SimBackend:
    """Puppets in pybullet. Construct (reads configs, no simulator), ``open``, tick, ``close``."""

    wall_clock = False  # simulated time moves only in ``advance``

    def __init__(self, body: str | Path = "puppet_reduced", physique: str | Path = "puppet_physique",
                 scene: Scene | str | Path | None = None, gui: bool = False, collisions: bool = False,
                 interpolate: bool = True, joint_space: Literal["canonical", "body"] = "canonical",
                 physical: int | None = None) -> None:
        """body: a reduced body (the shipped ``puppet_reduced``, 46 DOFs) or a canonical skeleton (``puppet``:
        all 88 DOFs), shipped name or path. joint_space: ``canonical`` (``open`` gets the runtime's canonical
        joints, mapped onto the body's) or ``body`` (the body's own joints, ``joints``, as the conformance
        check drives them). physical: how many pedestrians, the first ones (agents 0 .. physical - 1), are
        simulated; the others are posed kinematically (below). None: all of them."""
        if joint_space not in ("canonical", "body"):
            raise AmbleError(f"joint_space must be 'canonical' or 'body', got {joint_space!r}")
        if physical is not None and (isinstance(physical, bool) or not isinstance(physical, int) or physical < 0):
            raise AmbleError(f"physical: expected how many pedestrians are simulated (0 or more), got {physical!r}")
        self.physical = physical
        self.puppet: Puppet = load_puppet(body, physique)
        self.skeleton: Skeleton = self.puppet.skeleton
        self.physique: Physique = self.puppet.physique
        self.joint_space = joint_space
        self.scene: Scene = scene if isinstance(scene, Scene) else load_scene(scene or "plain")
        self.physics_hz = self.scene.physics_hz or self.physique.physics_hz
        for outfit in self.scene.clothes:
            unknown = sorted(set(outfit) - set(self.physique.colors))
            if unknown:
                raise AmbleError(f"configs/scenes/{self.scene.name}.yaml: pedestrians.clothes: expected surfaces of "
                                 f"the puppet ({', '.join(self.physique.colors)}), got {', '.join(unknown)}")
        self.gui, self.collisions, self.interpolate = gui, collisions, interpolate
        self.joints: tuple[JointSpec, ...] = self.puppet.joints  # what read() measures: the body's own joints
        self.client: int | None = None
        self.bodies: list[int] = []
        self.n_agents = 0
        self._map: JointMap | None = None
        self.is_physical = np.zeros(0, dtype=bool)  # per agent, once open
        self._tmp: tempfile.TemporaryDirectory[str] | None = None

    # -- lifecycle --------------------------------------------------------------------------------
    def open(self, joints: tuple[JointSpec, ...], n_agents: int, dt_s: float) -> None:
        """Start pybullet, build the scene and load one puppet per agent, standing at rest.

        joints: canonical joints (any of the canonical skeleton's; those not given count as 0 rad), or
        with joint_space ``body`` exactly ``self.joints``. Raises AmbleError when dt_s is not a whole
        number of physics steps, a joint is not one of those, or GUI mode is asked for without a display.
        """
        names = tuple(j.name for j in joints)
        if self.joint_space == "body":
            if names != self.puppet.skeleton.names:
                raise AmbleError(f"joint_space 'body' drives the puppet's own joints "
                                 f"{', '.join(self.puppet.skeleton.names)}; got {', '.join(names) or 'none'}")
        else:
            known = set(self.puppet.canonical.names)
            unknown = [name for name in names if name not in known]
            if unknown:
                raise AmbleError(f"the canonical skeleton has no joint {', '.join(unknown)}; "
                                 f"its joints: {', '.join(self.puppet.canonical.names)}")
            self._map = self.puppet.map(names)
            _log.info("body %s: %d joints from the canonical skeleton's %d; %s", self.puppet.name,
                      len(self.joints), len(self.puppet.canonical.dofs), self._map.describe())
        self.physics_steps(dt_s)  # checked before anything starts
        self._driven, self.n_agents, self._dt_s = tuple(joints), n_agents, dt_s
        if self.gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise AmbleError("--gui needs a display (DISPLAY is not set); leave it out to run headless")
        try:
            self._start(n_agents)
        except BaseException:
            self.close()  # nothing half-open is left behind
            raise

    def _start(self, n_agents: int) -> None:
        """Connect, build the scene, load and configure the puppets (open's work, which close undoes)."""
        with _quiet((1, 2)):  # the first import prints pybullet's build date on stderr: not the user's business
            import pybullet as pb

        self.client = pb.connect(pb.GUI if self.gui else pb.DIRECT)
        if self.client < 0:
            self.client = None
            raise AmbleError("pybullet could not open its " + ("GUI" if self.gui else "DIRECT") + " client")
        c = self.client
        pb.setTimeStep(1.0 / self.physics_hz, physicsClientId=c)
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=c)
        # The default sequential-impulse solver needs ~50 iterations to hold an 88-DOF chain of motors under
        # gravity (at 10 the spine folds); the direct Dantzig MLCP solves it exactly at the same cost (measured).
        with _quiet():  # pybullet's C code announces the solver switch on stdout
            pb.setPhysicsEngineParameter(constraintSolverType=pb.CONSTRAINT_SOLVER_LCP_DANTZIG, physicsClientId=c)
        build(c, self.scene)
        self._tmp = tempfile.TemporaryDirectory(prefix="amble-puppet-")
        start_m, heading = self.scene.placement(n_agents)
        stand_m = self.skeleton.standing_height_m
        flags = pb.URDF_USE_INERTIA_FROM_FILE
        if self.collisions:
            flags |= pb.URDF_USE_SELF_COLLISION | pb.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
        n_physical = n_agents if self.physical is None else min(self.physical, n_agents)
        self.is_physical = np.arange(n_agents) < n_physical  # (n_agents,)
        self.bodies = []  # the physical pedestrians' puppets
        for k in range(n_physical):
            path = Path(self._tmp.name) / f"puppet{k}.urdf"
            path.write_text(puppet_urdf(self.skeleton, self.physique, self.scene.clothes_of(k), f"puppet{k}",
                                        collision=self.collisions),
                            encoding="utf-8")
            self.bodies.append(pb.loadURDF(str(path), [start_m[k, 0], start_m[k, 1], stand_m],
                                           pb.getQuaternionFromEuler((0.0, 0.0, heading[k])), useFixedBase=True,
                                           flags=flags, physicsClientId=c))
        self._shown = [self._segments(k) for k in range(n_physical, n_agents)]  # the kinematic ones'
        heel, toe = (self.skeleton.sites[f"l_{s}"][1] for s in ("heel", "toe"))
        self._sole = [(heel + toe) / 2, (heel + toe) / 2 * [1, -1, 1]]
        lo, hi, _ = limits(self.joints)
        margin = self.physique.limit_margin_rad
        rest = np.clip(0.0, lo + margin, hi - margin)
        owner = {d: joint.name for joint in self.skeleton.joints for d in joint.dofs}
        effort = [self.physique.effort_nm[owner[self.skeleton.dof(j.name)]] for j in self.joints]
        self._forces = effort
        self._kp = [self.physique.position_gain[owner[self.skeleton.dof(j.name)]] for j in self.joints]
        self._kd = [self.physique.velocity_gain] * len(self.joints)
        if self.bodies:
            first = self.bodies[0]
            info = [pb.getJointInfo(first, i, physicsClientId=c) for i in range(pb.getNumJoints(first, c))]
            by_name = {row[1].decode(): row[0] for row in info}
            link = {row[12].decode(): row[0] for row in info}
            self._index = [by_name[name] for name in self.skeleton.names]
            self._feet = [link["l_ankle"], link["r_ankle"]]
        for body in self.bodies:
            if not self.collisions:  # the kinematic base would push other bodies around; puppets pass through
                for link_index in range(-1, len(info)):
                    pb.setCollisionFilterGroupMask(body, link_index, 0, 0, physicsClientId=c)
            for i, j, q, force, kp in zip(self._index, self.joints, rest, effort, self._kp):
                pb.resetJointState(body, i, q, 0.0, physicsClientId=c)
                pb.setJointMotorControl2(body, i, pb.POSITION_CONTROL, targetPosition=q, force=force,
                                         maxVelocity=j.max_velocity_rad_s, positionGain=kp,
                                         velocityGain=self.physique.velocity_gain, physicsClientId=c)
        self._target = np.tile(rest, (n_agents, 1))
        self._velocity = np.zeros_like(self._target)  # of the eased targets in the last tick, rad/s
        self._lo, self._hi = lo + margin, hi - margin
        self._written = np.tile(np.clip(0.0, *limits(self._driven)[:2]), (n_agents, 1))  # the last targets given
        self._previous = self._target.copy()
        self._root = np.column_stack([start_m[:, :2], np.full(n_agents, stand_m)])
        self._heading = heading.copy()
        self._root_before, self._heading_before = self._root.copy(), self._heading.copy()
        self._t_s = 0.0
        self._stance = np.full(n_physical, -1)
        self._stance_xy = np.zeros((n_physical, 2))
        self._slip_m = 0.0
        self._stance_s = 0.0
        self._slip_speeds: list[np.ndarray] = []
        self._walked_m = 0.0
        self._walked_s = 0.0
        self._last_root_xy = self._root[:n_physical, :2].copy()
        self._put = np.zeros(n_physical, dtype=bool)
        self._pose_kinematic()

    def _segments(self, agent: int) -> list[tuple[int, int]]:
        """A kinematic pedestrian: the shapes of each of its segments as a body with no joints and no mass (one per
        segment and colour), nothing for the physics step to do; (joint index, body id) each.

        Cheapest of what was measured (bench/bench_sim.py): a puppet's own multibody with its motors off still
        costs the step a quarter of what a driven one does (its 46 free joints), and setting its joints back
        after each step half as much again; these bodies cost the step next to nothing and are posed once a tick.
        """
        import pybullet as pb

        c = self.client
        geometry = {"box": pb.GEOM_BOX, "sphere": pb.GEOM_SPHERE, "cylinder": pb.GEOM_CYLINDER}
        palette = {**self.physique.colors, **self.scene.clothes_of(agent)}
        out = []
        for j, joint in enumerate(self.skeleton.joints):
            by_color: dict[str, list] = {}
            for shape in self.physique.shapes.get(joint.name, ()):
                by_color.setdefault(shape.color, []).extend(primitives(shape))
            for color, parts in by_color.items():
                for first in range(0, len(parts), _SHAPES_PER_BODY):
                    chunk = parts[first:first + _SHAPES_PER_BODY]
                    visual = pb.createVisualShapeArray(
                        shapeTypes=[geometry[kind] for kind, *_ in chunk],
                        halfExtents=[[d / 2 for d in dims] if kind == "box" else [0.0] * 3 for kind, dims, *_ in chunk],
                        radii=[0.0 if kind == "box" else dims[0] for kind, dims, *_ in chunk],
                        lengths=[dims[1] if kind == "cylinder" else 0.0 for kind, dims, *_ in chunk],
                        visualFramePositions=[centre.tolist() for _, _, centre, _ in chunk],
                        visualFrameOrientations=[pb.getQuaternionFromEuler(rpy(rot)) for *_, rot in chunk],
                        physicsClientId=c)
                    body = pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=visual,
                                              physicsClientId=c)
                    pb.changeVisualShape(body, -1, rgbaColor=palette[color], physicsClientId=c)
                    out.append((j, body))
        return out

    def _pose_kinematic(self) -> None:
        """Put each kinematic pedestrian's segments where its targets and root put them (``Skeleton.fk``: the
        frames of the puppet's links)."""
        import pybullet as pb

        if not self._shown:
            return
        kinematic = ~self.is_physical
        rot, pos = self.skeleton.fk(self._target[kinematic], self._root[kinematic], self._heading[kinematic])
        n_joints = len(self.skeleton.joints)
        angles = euler(rot.reshape(-1, 3, 3), (2, 1, 0))[:, ::-1].reshape(len(self._shown), n_joints, 3)
        for row, segments in enumerate(self._shown):
            for j, body in segments:
                pb.resetBasePositionAndOrientation(body, pos[row, j].tolist(),
                                                   pb.getQuaternionFromEuler(angles[row, j].tolist()),
                                                   physicsClientId=self.client)

    def physics_steps(self, dt_s: float) -> int:
        """Physics steps in dt_s; AmbleError naming both periods unless it is a whole number."""
        steps = dt_s * self.physics_hz
        if not (steps >= 1 - 1e-9 and abs(steps - round(steps)) < 1e-6):
            raise AmbleError(f"control period {dt_s:.6g} s ({1 / dt_s:.6g} Hz) is not a whole multiple of the "
                             f"physics step {1 / self.physics_hz:.6g} s ({self.physics_hz:g} Hz); choose a tick rate "
                             f"that divides {self.physics_hz:g} Hz, e.g. --rate 30")
        return int(round(steps))

    def close(self) -> None:
        """Disconnect (nothing is left running); safe to call twice."""
        if self.client is not None:
            import pybullet as pb

            try:
                pb.disconnect(physicsClientId=self.client)
            finally:
                self.client = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    # -- the tick ---------------------------------------------------------------------------------
    def set_root(self, root_m: np.ndarray, heading_rad: np.ndarray) -> None:
        """Where the walk puts each pelvis this tick: root_m (n_agents, 3) world m, heading_rad (n_agents,).
        The bases travel there during the next ``advance``, but for one put somewhere new (a crowd's newcomer at
        an entrance): it is there at once, and its feet's jump is not counted as slip."""
        root_m, heading_rad = np.array(root_m, dtype=float), np.array(heading_rad, dtype=float)
        put = np.linalg.norm(root_m[:, :2] - self._root[:, :2], axis=1) > _PUT_M
        self._root_before[put], self._heading_before[put] = root_m[put], heading_rad[put]
        self._put = put[self.is_physical]
        self._root, self._heading = root_m, heading_rad

    def write(self, targets_rad: np.ndarray) -> None:
        """targets_rad: (n_agents, n_joints given to open). Clamped to limits and rate-limited, then mapped onto the
        body's joints (``Puppet.map``); NaN raises ValueError."""
        self._require_open()
        targets_rad = np.asarray(targets_rad, dtype=float)
        if targets_rad.shape != self._written.shape:
            raise ValueError(f"targets of shape {targets_rad.shape}, expected {self._written.shape}")
        self._written = safe_targets(targets_rad, self._written, self._driven, self._dt_s)
        body = self._map(self._written) if self._map is not None else self._written
        # A motor holding a joint exactly at its limit, with pybullet's limit constraint on the same angle, is a
        # degenerate pair the solver mishandles (measured: the spine whipped past its limits): stay just inside.
        self._target = np.clip(body, self._lo, self._hi)  # advance eases from the last advanced target to this one

    def advance(self, dt_s: float) -> None:
        """Step the physics through dt_s, easing bases and targets from the last tick's to this tick's."""
        import pybullet as pb

        self._require_open()
        steps = self.physics_steps(dt_s)
        c = self.client
        turn = wrap_angle(self._heading - self._heading_before)
        for s in range(1, steps + 1):
            u = s / steps if self.interpolate else 1.0
            root = self._root_before + u * (self._root - self._root_before)
            heading = self._heading_before + u * turn
            target = self._previous + u * (self._target - self._previous)
            if s == 1 or self.interpolate:
                for k, body in enumerate(self.bodies):
                    pb.resetBasePositionAndOrientation(body, root[k].tolist(),
                                                       pb.getQuaternionFromEuler((0.0, 0.0, float(heading[k]))),
                                                       physicsClientId=c)
                    pb.setJointMotorControlArray(body, self._index, pb.POSITION_CONTROL,
                                                 targetPositions=target[k].tolist(), forces=self._forces,
                                                 positionGains=self._kp, velocityGains=self._kd, physicsClientId=c)
            pb.stepSimulation(physicsClientId=c)
        self._velocity = (self._target - self._previous) / dt_s
        self._pose_kinematic()
        self._root_before, self._heading_before = self._root, self._heading
        self._previous = self._target
        self._t_s += dt_s
        self._measure_slip(dt_s)

    def read(self) -> JointState:
        """Positions (n_agents, n_joints) rad and velocities rad/s: the physical pedestrians' measured
        (getJointStates), the kinematic ones' targets."""
        import pybullet as pb

        self._require_open()
        position, velocity = self._target.copy(), self._velocity.copy()
        for k, body in enumerate(self.bodies):  # the physical ones come first
            states = pb.getJointStates(body, self._index, physicsClientId=self.client)
            position[k] = [state[0] for state in states]
            velocity[k] = [state[1] for state in states]
        return JointState(position, velocity, {})

    def _require_open(self) -> None:
        if self.client is None:
            raise AmbleError("the sim backend is not open (open it first; it was closed or never opened)")

    # -- what it measures -------------------------------------------------------------------------
    def roots_m(self) -> np.ndarray:
        """Current base positions (n_agents, 3) m."""
        return self._root.copy()

    def headings_rad(self) -> np.ndarray:
        return self._heading.copy()

    def feet_m(self) -> np.ndarray:
        """World sole centres (n_physical, 2, 3) m of the left and right foot of each physical pedestrian, measured
        in the simulator."""
        import pybullet as pb

        out = np.empty((len(self.bodies), 2, 3))
        for k, body in enumerate(self.bodies):
            states = pb.getLinkStates(body, self._feet, computeForwardKinematics=True, physicsClientId=self.client)
            for side, (state, sole) in enumerate(zip(states, self._sole)):
                rot = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                out[k, side] = np.array(state[4]) + rot @ sole
        return out

    def _measure_slip(self, dt_s: float) -> None:
        """The physical pedestrians' stance feet (a kinematic one's feet are where the walk put them)."""
        physical = np.flatnonzero(self.is_physical)
        feet = self.feet_m()
        lower = np.argmin(feet[:, :, 2], axis=1)
        rows = np.arange(len(physical))
        xy = feet[rows, lower, :2]
        grounded = feet[rows, lower, 2] <= _STANCE_FOOT_M  # the ground is z = 0
        same = (lower == self._stance) & grounded & ~self._put
        if self._t_s > _STANCE_SETTLE_S and same.any():
            slide = np.linalg.norm(xy - self._stance_xy, axis=1)[same]
            self._slip_m += float(slide.sum())
            self._stance_s += dt_s * int(same.sum())
            self._slip_speeds.append(slide / dt_s)
        root_xy = self._root[physical, :2]
        if self._t_s > _STANCE_SETTLE_S:
            self._walked_m += float(np.linalg.norm(root_xy - self._last_root_xy, axis=1)[~self._put].sum())
            self._walked_s += dt_s * len(physical)
        self._last_root_xy = root_xy.copy()
        self._stance, self._stance_xy = np.where(grounded, lower, -1), xy

    def slip(self) -> Slip:
        """Stance-foot sliding so far (zeros before any stance was measured)."""
        speeds = np.concatenate(self._slip_speeds) if self._slip_speeds else np.zeros(1)
        return Slip(self._slip_m / self._stance_s if self._stance_s else 0.0, float(np.percentile(speeds, 95)),
                    self._stance_s, self._walked_m / self._walked_s if self._walked_s else 0.0)

    def status(self) -> str:
        s = self.slip()
        text = (f"stance-foot slip {1000 * s.mean_m_s:.1f} mm/s mean, {1000 * s.p95_m_s:.1f} mm/s 95th percentile "
                f"(walking {s.walking_m_s:.2f} m/s; {math.floor(s.stance_s)} s of stance)")
        n_physical = int(self.is_physical.sum())
        if n_physical < self.n_agents:
            which = f"agents 0-{n_physical - 1}" if n_physical > 1 else "agent 0" if n_physical else "none"
            text += f"; physical: {which}, the other {self.n_agents - n_physical} posed kinematically"
        return text
