"""Servo rigs (``configs/rigs/``): which servo drives which joint, and how canonical joints map onto them.

A rig joint's angle is a weighted sum of canonical skeleton joints plus an offset
(torso yaw = the sum of the spine yaw joints), so behaviour code drives every body
by the same canonical names. This module loads and validates a rig once, converts
radians to servo ticks and back (direction and zero offset), and maps the
runtime's canonical targets onto the rig's joints each tick (``RigMap``, a
``runtime.body.joints.JointMap``). It imports no servo SDK.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.base import config
from runtime.base.config import Node
from runtime.base.errors import AmbleError
from runtime.behaviour.resources import BY_LABEL, Resource, union
from runtime.body.joints import JointMap, JointSpec
from . import tables


@dataclass(frozen=True)
class ServoModel:
    """What a rig needs to know of a servo model: its position range and speed (e-manual figures via tables)."""

    name: str                      # "XL430-W250"
    number: int                    # what a ping reports (1060)
    min_ticks: int                 # the position range in position mode
    max_ticks: int
    zero_ticks: int                # the tick value the SDK's model file puts at 0 rad
    ticks_per_rad: float
    max_velocity_rad_s: float      # no-load speed at 12 V

    @staticmethod
    def named(name: str) -> ServoModel:
        spec = tables.model_spec(name)
        lo, hi = spec.ranges["Max Position Limit"]
        return ServoModel(spec.name, tables.control_table(spec.name).model_number, lo, hi,
                          tables.TICKS_PER_REV // 2, tables.TICKS_PER_REV / (2 * math.pi),
                          spec.no_load_speed_rpm * 2 * math.pi / 60)


_JOINT_KEYS = ("id", "model", "direction", "zero_offset_ticks", "min_rad", "max_rad", "max_velocity_rad_s",
               "max_acceleration_rad_s2", "rest_rad", "resource", "from", "offset_rad")
_RESOURCES = tuple(label for label in BY_LABEL if label != "legs")  # the legs belong to walking


@dataclass(frozen=True)
class RigJoint:
    name: str
    servo_id: int
    model: ServoModel
    direction: int               # +1 or -1: the servo's positive turn is the joint's positive (or negative) angle
    zero_ticks: int              # ticks at 0 rad: the model's zero plus the rig's zero offset
    min_rad: float
    max_rad: float
    max_velocity_rad_s: float    # safety: host rate limit and the servo's Profile Velocity
    max_acceleration_rad_s2: float
    rest_rad: float              # start-up and close ease to and from here
    resource: Resource           # lost when this joint is lost
    source: dict[str, float]     # canonical joint -> scale (the config's ``from``)
    offset_rad: float

    @property
    def spec(self) -> JointSpec:
        return JointSpec(self.name, self.min_rad, self.max_rad, self.max_velocity_rad_s)

    def to_ticks(self, angle_rad: float) -> int:
        return int(rad_to_ticks(np.array([angle_rad]), np.array([self.zero_ticks]), np.array([self.direction]),
                                self.model.ticks_per_rad)[0])

    def to_rad(self, ticks: int) -> float:
        return float(ticks_to_rad(np.array([ticks]), np.array([self.zero_ticks]), np.array([self.direction]),
                                  self.model.ticks_per_rad)[0])


@dataclass(frozen=True)
class BusSettings:
    port: str
    baud_bps: int
    factory_baud_bps: int
    protocol: float
    return_delay_us: int
    bus_watchdog_ms: int          # 0 = off; safety: servos stop when the host goes silent this long
    latency_ms: float             # USB adapter latency allowed for in each packet timeout


@dataclass(frozen=True)
class FaultPolicy:
    retries: int                  # extra group-read tries within one tick
    quarantine_after_ticks: int   # consecutive silent ticks before a servo is quarantined
    reprobe_every_s: float
    hardware_error_poll_s: float  # per servo
    startup_patience_s: float     # how long start-up keeps asking a servo on a bus that answers


@dataclass(frozen=True)
class ClosePolicy:
    timeout_s: float              # bound on easing to rest before torque off
    tolerance_rad: float


@dataclass(frozen=True)
class Rig:
    name: str
    file: str
    body: str
    bus: BusSettings
    faults: FaultPolicy
    close: ClosePolicy
    joints: tuple[RigJoint, ...]

    @property
    def specs(self) -> tuple[JointSpec, ...]:
        return tuple(j.spec for j in self.joints)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def resources(self, joint_names: set[str] | list[str]) -> Resource:
        """The body resources served by these rig joints."""
        return union(j.resource for j in self.joints if j.name in joint_names)


def rad_to_ticks(angle_rad: np.ndarray, zero_ticks: np.ndarray, direction: np.ndarray,
                 ticks_per_rad: float | np.ndarray) -> np.ndarray:
    """Goal ticks (int64, same shape) for joint angles: zero + direction * angle * ticks/rad, rounded."""
    return np.rint(zero_ticks + direction * np.asarray(angle_rad) * ticks_per_rad).astype(np.int64)


def ticks_to_rad(ticks: np.ndarray, zero_ticks: np.ndarray, direction: np.ndarray,
                 ticks_per_rad: float | np.ndarray) -> np.ndarray:
    """Joint angles (rad, same shape) for servo ticks; the inverse of ``rad_to_ticks`` up to rounding."""
    return direction * (np.asarray(ticks, dtype=np.float64) - zero_ticks) / ticks_per_rad


def canonical_names(body: str) -> tuple[str, ...]:
    """DOF names of the canonical skeleton a rig maps from (``configs/bodies/<body>.yaml``)."""
    from runtime.body.skeleton import load_body

    return load_body(body).names


def load_rig(name_or_path: str | Path) -> Rig:
    """Read and validate a rig by shipped name or path. Raises ConfigError naming file, key, expected, found."""
    path = config.resolve("rigs", name_or_path)
    root = config.load(path)
    root.mapping(allowed=("body", "bus", "faults", "close", "joints"))
    body = root.get("body", "puppet").string()
    try:
        canonical = canonical_names(body)
    except AmbleError as exc:
        raise root["body"].error(f"a body config in configs/bodies that loads ({exc})") from None
    known = set(canonical)

    bus = root["bus"]
    bus.mapping(allowed=("port", "baud_bps", "factory_baud_bps", "protocol", "return_delay_us", "bus_watchdog_ms",
                         "latency_ms"))
    settings = BusSettings(
        port=bus["port"].string(),
        baud_bps=_choice(bus["baud_bps"], tuple(tables.BAUD_RATE_BPS.values())),
        factory_baud_bps=_choice(bus.get("factory_baud_bps", 57600), tuple(tables.BAUD_RATE_BPS.values())),
        protocol=_protocol(bus.get("protocol", 2.0)),
        return_delay_us=_even(bus["return_delay_us"], 0, 508),
        bus_watchdog_ms=_multiple(bus["bus_watchdog_ms"], 20, 0, 2540),
        latency_ms=bus.get("latency_ms", 4).number(0.0, 100.0),
    )
    faults_node = root["faults"]
    faults_node.mapping(allowed=("retries", "quarantine_after_ticks", "reprobe_every_s", "hardware_error_poll_s",
                                 "startup_patience_s"))
    faults = FaultPolicy(
        retries=faults_node["retries"].integer(0, 10),
        quarantine_after_ticks=faults_node["quarantine_after_ticks"].integer(1, 1000),
        reprobe_every_s=faults_node["reprobe_every_s"].number(0.0, 3600.0, lo_open=True),
        hardware_error_poll_s=faults_node["hardware_error_poll_s"].number(0.0, 3600.0, lo_open=True),
        startup_patience_s=faults_node.get("startup_patience_s", 1.0).number(0.0, 60.0),
    )
    close_node = root["close"]
    close_node.mapping(allowed=("timeout_s", "tolerance_rad"))
    close = ClosePolicy(close_node["timeout_s"].number(0.0, 60.0, lo_open=True),
                        close_node["tolerance_rad"].number(0.0, 1.0, lo_open=True))

    joints: list[RigJoint] = []
    ids: dict[int, str] = {}
    entries = root["joints"].mapping()
    if not entries:
        raise root["joints"].error("at least one joint")
    for name, node in entries.items():
        node.mapping(allowed=_JOINT_KEYS)  # every key is required: node[key] raises naming a missing one
        servo_id = node["id"].integer(0, tables.MAX_ID)
        if servo_id in ids:
            raise node["id"].error(f"a servo ID not used by another joint ({ids[servo_id]} has ID {servo_id})",
                                     servo_id)
        ids[servo_id] = name
        model_name = node["model"].string()
        if tables.canonical_model(model_name) not in tables.MODELS:
            names = ", ".join(m.lower().replace("-", "_") for m in tables.MODELS)
            raise node["model"].error(f"a supported servo model (one of: {names})")
        model = ServoModel.named(model_name)
        direction = node["direction"].integer(-1, 1)
        if direction == 0:
            raise node["direction"].error("+1 or -1")
        zero_ticks = model.zero_ticks + node["zero_offset_ticks"].integer(model.min_ticks - model.zero_ticks,
                                                                             model.max_ticks - model.zero_ticks)
        # The servo's range in this joint's angles, through zero offset and direction.
        ends = ticks_to_rad(np.array([model.min_ticks, model.max_ticks]), zero_ticks, direction, model.ticks_per_rad)
        lo_rad, hi_rad = float(ends.min()), float(ends.max())
        min_rad, max_rad = node["min_rad"].number(), node["max_rad"].number()
        for key, value in (("min_rad", min_rad), ("max_rad", max_rad)):
            if not lo_rad <= value <= hi_rad:
                raise node[key].error(f"an angle within the servo's range, {lo_rad:.4f}..{hi_rad:.4f} rad "
                                        f"({model.min_ticks}..{model.max_ticks} ticks through zero_offset_ticks "
                                        "and direction)")
        if not min_rad < max_rad:
            raise node["max_rad"].error(f"a number > min_rad ({min_rad:g})")
        vmax = node["max_velocity_rad_s"].number(0.0, model.max_velocity_rad_s, lo_open=True)
        amax = node["max_acceleration_rad_s2"].number(0.0, 1000.0, lo_open=True)
        rest = node["rest_rad"].number(min_rad, max_rad)
        resource = BY_LABEL[node["resource"].string(_RESOURCES)]
        source: dict[str, float] = {}
        mapping = node["from"]
        if not isinstance(mapping.value, dict) or not mapping.value:
            raise mapping.error("a mapping from canonical joints to scales, e.g. {neck_yaw: 1.0}")
        for canon, scale_node in mapping.items():
            if canon not in known:
                close_names = difflib.get_close_matches(canon, canonical, n=3)
                hint = f"; did you mean: {', '.join(close_names)}?" if close_names else \
                    f" (see configs/bodies/{body}.yaml)"
                raise scale_node.error(f"a canonical joint of body {body!r}{hint}", canon)
            scale = scale_node.number(-10.0, 10.0)
            if scale == 0.0:
                raise scale_node.error("a non-zero scale (leave the joint out instead)")
            source[canon] = scale
        offset = node["offset_rad"].number(-math.pi, math.pi)
        joints.append(RigJoint(name, servo_id, model, direction, zero_ticks, min_rad, max_rad, vmax, amax, rest,
                               resource, source, offset))
    return Rig(Path(path).stem, root.file, body, settings, faults, close, tuple(joints))


class RigMap(JointMap):
    """Canonical joint targets -> rig joint targets (``runtime.body.joints.JointMap``, from the rig's ``from``
    and ``offset_rad``): rig = matrix @ canonical + offset. ``driven`` are the canonical joints the runtime
    writes, in its column order."""

    def __init__(self, rig: Rig, driven: tuple[str, ...]) -> None:
        super().__init__([j.source for j in rig.joints], [j.offset_rad for j in rig.joints], driven, "rig")


def _choice(node: Node, choices: tuple[int, ...]) -> int:
    if isinstance(node.value, bool) or node.value not in choices:
        raise node.error(f"one of: {', '.join(map(str, choices))}")
    return int(node.value)


def _protocol(node: Node) -> float:
    if isinstance(node.value, bool) or node.value != 2.0:
        raise node.error("2.0 (the only Dynamixel protocol amble speaks)")
    return 2.0


def _even(node: Node, lo: int, hi: int) -> int:
    value = node.integer(lo, hi)
    if value % 2:
        raise node.error(f"an even integer {lo}..{hi} (the servo counts in 2 us steps)")
    return value


def _multiple(node: Node, step: int, lo: int, hi: int) -> int:
    value = node.integer(lo, hi)
    if value % step:
        raise node.error(f"a multiple of {step} in {lo}..{hi} (the servo counts in {step} ms steps)")
    return value
