"""The simulated puppet's body: the canonical skeleton itself, or a reduced body mapped from it.

pybullet's step costs about the square of the number of motors (``bench/bench_sim.py``),
and 51 of the canonical skeleton's 88 DOFs are its spine. A reduced body
(``configs/bodies/puppet_reduced.yaml``) merges chains of consecutive canonical joints
into one joint each: each DOF of a merged joint is driven as the sum of the same DOF of
its canonical joints, through the same ``JointMap`` a servo rig uses (each body joint =
sum of scale x canonical joint + offset; here every scale is 1 and every offset 0), and
its limits and velocity limit are what those sums can reach (``mapped_spec``). A merged
joint sits at the middle of its chain (the mean of its joints' rest positions: there one
turn moves what is above the chain as the chain's spread turn does, to first order); its
link carries the chain's segments (shapes and masses, where they are at rest), so the body
looks the same and, at rest, every joint the two share is exactly where the canonical
skeleton has it. Every canonical joint not merged is a joint of the body, driven one to one.

Where it sits: ``SimBackend`` loads a ``Puppet`` at construction (no simulator), builds
its URDF from ``skeleton`` and ``physique`` (``sim.urdf``), and maps each tick's
canonical targets with ``Puppet.map``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from runtime.base import config
from runtime.base.config import Node
from runtime.base.errors import AmbleError
from runtime.body.joints import JointMap, JointSpec, mapped_spec
from runtime.body.skeleton import Joint, Skeleton, load_body

from .urdf import Physique, Shape, load_physique


@dataclass(frozen=True)
class Puppet:
    """A simulated body: its own skeleton and physique, and how each of its DOFs follows the canonical ones."""

    name: str
    skeleton: Skeleton                    # the body's joints: its DOFs are the simulator's revolute joints
    physique: Physique                    # per joint of this body
    canonical: Skeleton                   # the skeleton the runtime drives
    sources: tuple[dict[str, float], ...]  # per DOF of this body: canonical DOF -> scale

    @property
    def joints(self) -> tuple[JointSpec, ...]:
        return self.skeleton.dofs

    @property
    def reduced(self) -> bool:
        return len(self.skeleton.dofs) < len(self.canonical.dofs)

    def map(self, driven: tuple[str, ...]) -> JointMap:
        """The mapping from these canonical joints (the runtime's column order) onto this body's DOFs."""
        return JointMap(self.sources, np.zeros(len(self.sources)), driven, "puppet")


def load_puppet(name_or_path: str | Path = "puppet_reduced", physique: str | Path = "puppet_physique") -> Puppet:
    """A body config: a reduced body (``body`` + ``merge``) or a canonical skeleton (``configs/bodies/puppet.yaml``:
    the puppet is then the skeleton, one to one). ConfigError names file and key of any bad value."""
    path = config.resolve("bodies", name_or_path)
    root = config.load(path)
    if not (isinstance(root.value, dict) and {"body", "merge"} & set(root.value)):
        skeleton = load_body(path)
        return Puppet(path.stem, skeleton, load_physique(skeleton, physique), skeleton,
                      tuple({name: 1.0} for name in skeleton.names))
    root.mapping(allowed=("body", "merge"))
    try:
        canonical = load_body(root["body"].string())
    except AmbleError as exc:
        raise root["body"].error(f"a canonical skeleton in configs/bodies that loads ({exc})") from None
    skeleton, merged_into, within, sources = _merged(canonical, root["merge"])
    merged = _merged_physique(load_physique(canonical, physique), canonical, skeleton, merged_into, within)
    return Puppet(path.stem, skeleton, merged, canonical, sources)


def _merged(canonical: Skeleton, merge: Node
            ) -> tuple[Skeleton, list[int], list[np.ndarray], tuple[dict[str, float], ...]]:
    """The reduced skeleton; per canonical joint, the index of the body joint it went into and where it is
    in that joint's frame at rest (3,) m; per DOF of the body, its sources (canonical DOF -> scale)."""
    names = [j.name for j in canonical.joints]
    groups: dict[int, str] = {}     # canonical joint index -> merged joint name
    firsts: dict[int, str] = {}     # first canonical joint of each chain -> merged joint name
    entries = merge.mapping()
    if not entries:
        raise merge.error("at least one merged joint, e.g. {spine_lower: [spine0, spine1, spine2, spine3]}")
    for name, node in entries.items():
        if name in names:
            raise node.error(f"a name that is not a canonical joint's ({name} is one)", name)
        chain = node.seq()
        if len(chain) < 2:
            raise node.error("a list of at least two canonical joints, each the child of the one before")
        indices = []
        for item in chain:
            joint = item.string()
            if joint not in names:
                raise item.error(f"a joint of the canonical skeleton (one of: {', '.join(names)})")
            j = names.index(joint)
            if j in groups:
                raise item.error(f"a joint not merged already ({joint} is in {groups[j]})")
            if indices and canonical.joints[j].parent != indices[-1]:
                parent = canonical.joints[j].parent
                raise item.error(f"the child of {names[indices[-1]]} (each joint of a chain is the child of the one "
                                 f"before; {joint}'s parent is {names[parent] if parent >= 0 else 'none'})")
            if indices and not _same_dofs(canonical, indices[0], j):
                raise item.error(f"a joint with the DOFs of {names[indices[0]]} (the same names, axes and signs, "
                                 "in the same order: a merged DOF is their sum)")
            indices.append(j)
            groups[j] = name
        firsts[indices[0]] = name
    merged_into: list[int] = []
    within: list[np.ndarray] = []
    joints: list[Joint] = []
    dofs: list[JointSpec] = []
    sources: list[dict[str, float]] = []
    by_name = {d.name: d for d in canonical.dofs}
    for j, joint in enumerate(canonical.joints):
        if j in groups and j not in firsts:  # a later joint of a chain: part of the joint its chain went into
            merged_into.append(merged_into[joint.parent])
            within.append(within[joint.parent] + joint.offset_m)
            continue
        name = firsts.get(j, joint.name)
        members = [m for m, g in groups.items() if g == name] if j in firsts else [j]
        indices = []
        for k, d in enumerate(joint.dofs):
            suffix = canonical.dofs[d].name[len(joint.name) + 1:]
            source = {canonical.dofs[canonical.joints[m].dofs[k]].name: 1.0 for m in members}
            indices.append(len(dofs))
            dofs.append(mapped_spec(f"{name}_{suffix}", source, 0.0, by_name))
            sources.append(source)
        # A turn spread evenly over a chain moves what is above it as the same turn about the chain's mean
        # position would (to first order in the angle): the merged joint sits there.
        along = np.cumsum([np.zeros(3)] + [canonical.joints[m].offset_m for m in members[1:]], axis=0)
        pivot = along.mean(axis=0)
        parent = merged_into[joint.parent] if joint.parent >= 0 else -1
        offset = joint.offset_m + (within[joint.parent] if joint.parent >= 0 else 0.0) + pivot
        merged_into.append(len(joints))
        within.append(-pivot)
        joints.append(Joint(name, parent, offset, tuple(indices), joint.axes, joint.signs))
    sites = {name: (merged_into[j], within[j] + offset) for name, (j, offset) in canonical.sites.items()}
    spine = tuple(dict.fromkeys(merged_into[j] for j in canonical.spine))
    lower = {merged_into[j] for j in canonical.lower_spine}
    return (Skeleton(canonical.height_m, tuple(joints), tuple(dofs), sites, spine, max(len(spine) - len(lower), 0)),
            merged_into, within, tuple(sources))


def _same_dofs(skeleton: Skeleton, a: int, b: int) -> bool:
    ja, jb = skeleton.joints[a], skeleton.joints[b]
    suffixes = [[skeleton.dofs[d].name[len(j.name) + 1:] for d in j.dofs] for j in (ja, jb)]
    return ja.axes == jb.axes and ja.signs == jb.signs and suffixes[0] == suffixes[1]


def _merged_physique(physique: Physique, canonical: Skeleton, skeleton: Skeleton, merged_into: list[int],
                     within: list[np.ndarray]) -> Physique:
    """The canonical physique on the reduced skeleton: a merged joint's link carries its chain's shapes where
    they are at rest, their masses summed; its motors have the strongest of the chain's effort and the softest of
    its position gains."""
    effort: dict[str, float] = {}
    gain: dict[str, float] = {}
    mass: dict[str, float] = {}
    shapes: dict[str, tuple[Shape, ...]] = {}
    for j, joint in enumerate(canonical.joints):
        target = skeleton.joints[merged_into[j]].name
        effort[target] = max(effort.get(target, 0.0), physique.effort_nm[joint.name])
        gain[target] = min(gain.get(target, 1.0), physique.position_gain[joint.name])
        if joint.name in physique.mass_kg:
            mass[target] = mass.get(target, 0.0) + physique.mass_kg[joint.name]
        moved = tuple(replace(s, at_m=s.at_m + within[j]) for s in physique.shapes.get(joint.name, ()))
        if moved:
            shapes[target] = shapes.get(target, ()) + moved
    return replace(physique, effort_nm=effort, position_gain=gain, mass_kg=mass, shapes=shapes)
