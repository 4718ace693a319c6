"""The puppet's URDF, generated from its body's skeleton (``sim.puppet``: the reduced body or the canonical
skeleton, ``configs/bodies/``) and its physique.

One revolute joint per skeleton DOF, named as the DOF (``l_shoulder_pitch``), so the
simulator and a servo rig share joint semantics. A skeleton joint with several DOFs
becomes a chain of revolutes through light links, composed in the skeleton's order
about its signed axes, so pybullet's link frames are exactly ``Skeleton.fk``'s. The
last link of a chain carries the segment's shapes (boxes, spheres, and capsules made
of a cylinder and two spheres: URDF has no capsule), its mass and a box inertia.
Limits, effort and velocity come from the configs. The base link ``root`` is where
the walk puts the pelvis.

The text is one element per line: pybullet's URDF reader silently breaks lines over
8 KB.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.base import config
from runtime.base.config import Node
from runtime.body.skeleton import Skeleton, euler

ROOT_LINK = "root"
_SHAPE_KINDS = ("box", "capsule", "sphere")


@dataclass(frozen=True)
class Shape:
    """One primitive in a segment's frame. size_m: box (3,) edge lengths; capsule (radius, length);
    sphere (radius,). at_m (3,) centre; rotation (3, 3) of the shape's frame (a capsule's axis is its z)."""

    kind: str
    size_m: tuple[float, ...]
    at_m: np.ndarray
    rotation: np.ndarray
    color: str
    visual_only: bool


@dataclass(frozen=True)
class Physique:
    """What only a simulated body needs, per skeleton joint (l_* already mirrored, spine expanded)."""

    body: str
    physics_hz: float
    position_gain: dict[str, float]       # joint name -> Kp of each of its DOFs (pybullet's positionGain)
    velocity_gain: float
    limit_margin_rad: float               # motor targets stay this far inside the joint limits
    light_link_kg: float
    effort_nm: dict[str, float]           # joint name -> max torque of each of its DOFs, N m
    mass_kg: dict[str, float]             # joint name -> mass of its segment, kg
    shapes: dict[str, tuple[Shape, ...]]  # joint name -> shapes on its segment link
    colors: dict[str, tuple[float, float, float, float]]  # surface name -> default RGBA


def load_physique(skeleton: Skeleton, name_or_path: str | Path = "puppet_physique") -> Physique:
    """Read a physique config for this skeleton; ConfigError names any bad or missing value."""
    root = config.load(config.resolve("bodies", name_or_path))
    root.mapping(allowed=("body", "reference_height_m", "mass_kg", "light_link_kg", "physics_hz", "motor",
                          "effort_nm", "colors", "torso", "segments"))
    scale = skeleton.height_m / root["reference_height_m"].number(0.5, 2.5)
    total_kg = root["mass_kg"].number(1.0, 500.0)
    motor = root["motor"]
    motor.mapping(allowed=("position_gain", "position_gain_per_joint", "velocity_gain", "limit_margin_rad"))
    colors = {name: node.rgba() for name, node in root["colors"].items()}
    names = [j.name for j in skeleton.joints]
    spine = {skeleton.joints[j].name for j in skeleton.spine}

    def per_joint(node: Node, every: bool) -> dict[str, Node]:
        """A mapping keyed by joint (l_* mirrored to r_*, ``spine`` for every spine joint)."""
        out = {}
        for key, value in node.items():
            targets = sorted(spine) if key == "spine" else [key] + (["r_" + key[2:]] if key.startswith("l_") else [])
            if any(t not in names for t in targets):
                raise value.error(f"a joint of the skeleton (one of: spine, "
                                  f"{', '.join(n for n in names if n not in spine and not n.startswith('r_'))})", key)
            out.update({t: value for t in targets})
        missing = [n for n in names if n not in out]
        if every and missing:
            raise node.error(f"an entry for every joint (missing: {', '.join(missing)})", sorted(node.value))
        return out

    effort = {name: n.number(0.0, 10000.0, lo_open=True)
              for name, n in per_joint(root["effort_nm"], every=True).items()}

    def gains() -> dict[str, float]:
        """Kp per joint: the motor's position_gain but where position_gain_per_joint says otherwise (read where the
        Physique is made, beside the motor's other values, so errors are found in the order of the file)."""
        gain = motor["position_gain"].number(0.0, 1.0, lo_open=True)
        return {name: gain for name in names} | {
            name: n.number(0.0, 1.0, lo_open=True)
            for name, n in per_joint(motor.get("position_gain_per_joint", {}), every=False).items()}

    masses: dict[str, float] = {}
    shapes: dict[str, tuple[Shape, ...]] = {}
    for name, node in per_joint(root["segments"], every=False).items():
        node.mapping(allowed=("mass", "shapes"))
        masses[name] = node["mass"].number(0.0, 1.0, lo_open=True) * total_kg
        mirror = name.startswith("r_")
        shapes[name] = tuple(_shape(s, scale, colors, mirror) for s in node["shapes"].seq())
    torso = root["torso"]
    torso.mapping(allowed=("mass", "color", "extra_top_m", "profile"))
    for name, slab in _torso(skeleton, torso, scale, colors).items():
        shapes[name] = shapes.get(name, ()) + (slab,)
        masses[name] = masses.get(name, 0.0) + torso["mass"].number(0.0, 1.0, lo_open=True) * total_kg / len(spine)
    return Physique(
        body=root["body"].string(), physics_hz=root["physics_hz"].number(30.0, 10000.0),
        position_gain=gains(),
        velocity_gain=motor["velocity_gain"].number(0.0, 10.0),
        limit_margin_rad=motor["limit_margin_rad"].number(0.0, 0.05),
        light_link_kg=root["light_link_kg"].number(0.0, 10.0, lo_open=True),
        effort_nm=effort, mass_kg=masses, shapes=shapes, colors=colors)


def _point(node: Node, scale: float, mirror: bool) -> np.ndarray:
    return node.numbers(3, -5.0, 5.0, "[x, y, z] in metres") * scale * ([1, -1, 1] if mirror else 1)


def _shape(node: Node, scale: float, colors: dict[str, object], mirror: bool) -> Shape:
    fields = node.mapping(allowed=(*_SHAPE_KINDS, "at", "from", "to", "color", "visual_only"))
    kinds = [k for k in _SHAPE_KINDS if k in fields]
    if len(kinds) != 1:
        raise node.error(f"exactly one shape kind ({', '.join(_SHAPE_KINDS)})", sorted(fields))
    kind = kinds[0]
    color = node["color"].string(tuple(colors))
    visual_only = node.get("visual_only", False).boolean()
    if kind == "capsule":
        start, end = _point(node["from"], scale, mirror), _point(node["to"], scale, mirror)
        length = float(np.linalg.norm(end - start))
        if length <= 0.0:
            raise node["to"].error("a point different from `from`")
        radius = node["capsule"].number(0.0, 1.0, lo_open=True) * scale
        return Shape(kind, (radius, length), (start + end) / 2, _z_onto(end - start), color, visual_only)
    at = _point(node["at"], scale, mirror)
    if kind == "sphere":
        return Shape(kind, (node["sphere"].number(0.0, 1.0, lo_open=True) * scale,), at, np.eye(3), color, visual_only)
    size = node["box"].seq()
    if len(size) != 3:
        raise node["box"].error("[x, y, z] edge lengths in metres")
    return Shape(kind, tuple(s.number(0.0, 5.0, lo_open=True) * scale for s in size), at, np.eye(3), color,
                 visual_only)


def _torso(skeleton: Skeleton, torso: Node, scale: float, colors: dict[str, object]) -> dict[str, Shape]:
    """A box slab on every spine link, from its joint to the next, sized by the depth/width profile."""
    rows = np.array([[p.number() for p in row.seq()] for row in torso["profile"].seq()])
    if rows.ndim != 2 or rows.shape[1] != 3 or np.any(np.diff(rows[:, 0]) <= 0) or rows[0, 0] > 0 or rows[-1, 0] < 1:
        raise torso["profile"].error("rows [fraction, depth_m, width_m] with fractions rising from 0 to 1")
    color = torso["color"].string(tuple(colors))
    extra = torso["extra_top_m"].number(0.0, 0.5) * scale
    neck = skeleton.joints[skeleton.joint("neck")]
    n = len(skeleton.spine)
    out = {}
    for k, j in enumerate(skeleton.spine):
        following = skeleton.joints[skeleton.spine[k + 1]] if k + 1 < n else neck
        height = float(np.linalg.norm(following.offset_m)) + (extra if k + 1 == n else 0.0)
        u = k / max(n - 1, 1)
        depth, width = (np.interp(u, rows[:, 0], rows[:, c]) * scale for c in (1, 2))
        out[skeleton.joints[j].name] = Shape("box", (float(depth), float(width), height),
                                             np.array([0.0, 0.0, height / 2]), np.eye(3), color, False)
    return out


def _z_onto(direction: np.ndarray) -> np.ndarray:
    """A rotation whose z column is along ``direction``."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def rpy(rot: np.ndarray) -> np.ndarray:
    """URDF roll, pitch, yaw (fixed axes x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll))."""
    return euler(rot[None], (2, 1, 0))[0, ::-1]


def _f(values: object) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.atleast_1d(values))


def primitives(shape: Shape) -> list[tuple[str, tuple[float, ...], np.ndarray, np.ndarray]]:
    """URDF primitives (kind, dimensions, centre, rotation) of a shape: a capsule is a cylinder and two spheres."""
    if shape.kind != "capsule":
        return [(shape.kind, shape.size_m, shape.at_m, shape.rotation)]
    radius, length = shape.size_m
    axis = shape.rotation[:, 2] * length / 2
    return [("cylinder", (radius, length), shape.at_m, shape.rotation),
            ("sphere", (radius,), shape.at_m - axis, np.eye(3)), ("sphere", (radius,), shape.at_m + axis, np.eye(3))]


def _geometry(kind: str, dims: tuple[float, ...]) -> str:
    if kind == "box":
        return f'<box size="{_f(dims)}"/>'
    if kind == "sphere":
        return f'<sphere radius="{_f(dims[0])}"/>'
    return f'<cylinder radius="{_f(dims[0])}" length="{_f(dims[1])}"/>'


def _half_extent(kind: str, dims: tuple[float, ...], rot: np.ndarray) -> np.ndarray:
    """Half the axis-aligned extent (3,) of a primitive."""
    if kind == "box":
        return np.abs(rot) @ (np.array(dims) / 2)
    if kind == "sphere":
        return np.full(3, dims[0])
    radius, length = dims
    return np.abs(rot[:, 2]) * length / 2 + radius * np.sqrt(np.maximum(1.0 - rot[:, 2] ** 2, 0.0))


def _bounds(shapes: tuple[Shape, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounding box (lo, hi) of a segment's shapes, for its inertia."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for shape in shapes:
        for kind, dims, centre, rot in primitives(shape):
            half = _half_extent(kind, dims, rot)
            lo, hi = np.minimum(lo, centre - half), np.maximum(hi, centre + half)
    return lo, hi


def puppet_urdf(skeleton: Skeleton, physique: Physique,
                colors: dict[str, tuple[float, float, float, float]] | None = None, name: str = "puppet",
                collision: bool = True) -> str:
    """The URDF text of the puppet, newline-separated. ``colors`` overrides surface colours (a pedestrian's
    clothes); without ``collision`` the links have no collision shapes (a world where nothing collides)."""
    palette = {**physique.colors, **(colors or {})}
    lines = ['<?xml version="1.0"?>', f'<robot name="{name}">']
    for surface, rgba in palette.items():
        lines += [f'<material name="{surface}">', f'<color rgba="{_f(rgba)}"/>', "</material>"]
    lines += _link(ROOT_LINK, physique.light_link_kg, (), collision)
    segment_link = {}
    for joint in skeleton.joints:
        parent = ROOT_LINK if joint.parent < 0 else segment_link[skeleton.joints[joint.parent].name]
        for k, (d, axis, sign) in enumerate(zip(joint.dofs, joint.axes, joint.signs)):
            spec = skeleton.dofs[d]
            last = k == len(joint.dofs) - 1
            child = joint.name if last else f"{spec.name}_link"
            if last:
                lines += _link(child, physique.mass_kg.get(joint.name, physique.light_link_kg),
                               physique.shapes.get(joint.name, ()), collision)
            else:
                lines += _link(child, physique.light_link_kg, (), collision)
            direction = np.zeros(3)
            direction[axis] = sign
            origin = joint.offset_m if k == 0 else np.zeros(3)
            lines += [f'<joint name="{spec.name}" type="revolute">', f'<parent link="{parent}"/>',
                      f'<child link="{child}"/>', f'<origin xyz="{_f(origin)}" rpy="0 0 0"/>',
                      f'<axis xyz="{_f(direction)}"/>',
                      f'<limit lower="{_f(spec.min_rad)}" upper="{_f(spec.max_rad)}" '
                      f'effort="{_f(physique.effort_nm[joint.name])}" velocity="{_f(spec.max_velocity_rad_s)}"/>',
                      "</joint>"]
            parent = child
        segment_link[joint.name] = parent
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _link(name: str, mass_kg: float, shapes: tuple[Shape, ...], collision: bool) -> list[str]:
    if shapes:
        lo, hi = _bounds(shapes)
        centre, extent = (lo + hi) / 2, hi - lo
    else:
        centre, extent = np.zeros(3), np.full(3, 0.02)
    ixx, iyy, izz = (mass_kg / 12.0 * (extent[(i + 1) % 3] ** 2 + extent[(i + 2) % 3] ** 2) for i in range(3))
    lines = [f'<link name="{name}">', "<inertial>", f'<origin xyz="{_f(centre)}" rpy="0 0 0"/>',
             f'<mass value="{_f(mass_kg)}"/>',
             f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/>', "</inertial>"]
    for shape in shapes:
        for kind, dims, centre, rot in primitives(shape):
            origin, geometry = f'<origin xyz="{_f(centre)}" rpy="{_f(rpy(rot))}"/>', _geometry(kind, dims)
            lines += ["<visual>", origin, "<geometry>", geometry, "</geometry>",
                      f'<material name="{shape.color}"/>', "</visual>"]
            if collision and not shape.visual_only:
                lines += ["<collision>", origin, "<geometry>", geometry, "</geometry>", "</collision>"]
    lines.append("</link>")
    return lines
