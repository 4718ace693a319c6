"""Scenes (``configs/scenes/``): the world the puppets walk in, where they start, and the camera.

A scene is a ground, flat strips on it (a walkway, a curb), a few objects that draw
attention (a kiosk, a bench, a sign) whose look-at points look-around PARs target by
name, start slots for the pedestrians (position and heading; more pedestrians than
slots reuse them further back), clothes cycled over the pedestrians, and the camera
that follows the group. Loading reads no simulator; ``build`` puts the scenery into a
pybullet world.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.base import config
from runtime.base.config import Node

from .crowd import CrowdConfig, load_crowd

RGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class Box:
    """A box (visual only): centre (3,) m in world (after placing its object), edge lengths (3,) m."""

    at_m: np.ndarray
    size_m: np.ndarray
    yaw_rad: float
    color: RGBA


@dataclass(frozen=True)
class Camera:
    fps: float                # frames per second of a rendered video
    size_px: tuple[int, int]  # width, height, unless --render-size says otherwise
    azimuth_rad: float        # direction from the target to the eye, from +x toward +y
    elevation_rad: float      # above the horizontal
    distance_m: tuple[float, float]  # at least, at most; fitted to hold the group in view
    margin_m: float           # room kept around the group
    target_height_m: float    # the point followed is the group's centre at this height
    fov_deg: float            # vertical field of view
    smoothing_s: float        # time constant of the camera's following (0: rigid)
    follow_heading_rad: float | None  # follow the pedestrians heading within 90 degrees of this; None: all
    min_figure_px: float = 0.0  # the camera comes no farther than keeps a person at the target this tall (0: any)


@dataclass(frozen=True)
class Scene:
    name: str
    ground: Box
    boxes: tuple[Box, ...]            # every strip and object part
    objects_m: dict[str, np.ndarray]  # object name -> world look-at point (3,), for look-around PARs
    slots_m: np.ndarray               # (n_slots, 2) start positions
    slot_heading_rad: np.ndarray      # (n_slots,)
    repeat_back_m: float              # a slot reused by the next round of pedestrians is this far further back
    clothes: tuple[dict[str, RGBA], ...]
    camera: Camera
    physics_hz: float | None          # overrides the physique's step rate when given (crowds trade it for speed)
    crowd: CrowdConfig | None = None  # navigation and flow of the pedestrians (sim.crowd); None: they walk on

    def placement(self, n_agents: int) -> tuple[np.ndarray, np.ndarray]:
        """Start positions (n, 3) m (z 0: the walk sets the height) and headings (n,) rad."""
        k = np.arange(n_agents) % len(self.slots_m)
        rounds = np.arange(n_agents) // len(self.slots_m)
        heading = self.slot_heading_rad[k]
        back = (rounds * self.repeat_back_m)[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
        return np.column_stack([self.slots_m[k] - back, np.zeros(n_agents)]), heading

    def clothes_of(self, agent: int) -> dict[str, RGBA]:
        return self.clothes[agent % len(self.clothes)] if self.clothes else {}


def load_scene(name_or_path: str | Path) -> Scene:
    """Read a scene config; ConfigError names any bad value."""
    path = config.resolve("scenes", name_or_path)
    root = config.load(path)
    root.mapping(allowed=("ground", "strips", "objects", "pedestrians", "crowd", "camera", "physics_hz"))
    ground = root["ground"]
    ground.mapping(allowed=("size", "color"))
    size = ground["size"].numbers(2, 1.0, 10000.0)
    ground_box = Box(np.array([0.0, 0.0, -0.005]), np.array([*size, 0.01]), 0.0, ground["color"].rgba())
    boxes = []
    for _, strip in root.get("strips", {}).items():
        strip.mapping(allowed=("at", "size", "height", "color"))
        height = strip.get("height", 0.004).number(0.0, 100.0, lo_open=True)
        boxes.append(Box(np.array([*strip["at"].numbers(2), height / 2]),
                         np.array([*strip["size"].numbers(2, 0.0), height]), 0.0, strip["color"].rgba()))
    objects = {}
    for name, node in root.get("objects", {}).items():
        node.mapping(allowed=("at", "yaw_deg", "look_at", "parts"))
        at = np.array([*node["at"].numbers(2), 0.0])
        yaw = np.radians(node.get("yaw_deg", 0.0).number(-360.0, 360.0))
        turn = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
        objects[name] = at + turn @ node["look_at"].numbers(3)
        for part in node["parts"].seq():
            part.mapping(allowed=("box", "at", "color"))
            boxes.append(Box(at + turn @ part["at"].numbers(3), part["box"].numbers(3, 0.0), float(yaw),
                             part["color"].rgba()))
    walkers = root["pedestrians"]
    walkers.mapping(allowed=("slots", "repeat_back_m", "clothes"))
    slots, headings = [], []
    for slot in walkers["slots"].seq():
        slot.mapping(allowed=("at", "heading_deg"))
        slots.append(slot["at"].numbers(2))
        headings.append(np.radians(slot["heading_deg"].number(-360.0, 360.0)))
    if not slots:
        raise walkers["slots"].error("at least one start slot", [])
    clothes = tuple({surface: c.rgba() for surface, c in outfit.items()}
                    for outfit in walkers.get("clothes", []).seq())
    physics = root["physics_hz"].number(30.0, 10000.0) if root.has("physics_hz") else None
    return Scene(path.stem, ground_box, tuple(boxes), objects, np.array(slots), np.array(headings),
                 walkers["repeat_back_m"].number(0.0, 100.0), clothes, _camera(root["camera"]), physics,
                 load_crowd(root["crowd"]) if root.has("crowd") else None)


def _camera(node: Node) -> Camera:
    node.mapping(allowed=("fps", "size", "azimuth_deg", "elevation_deg", "distance_m", "margin_m",
                          "target_height_m", "fov_deg", "smoothing_s", "follow_heading_deg", "min_figure_px"))
    size = node["size"].seq()
    if len(size) != 2:
        raise node["size"].error("[width, height] in pixels")
    distance = node["distance_m"].numbers(2, 0.5, 1000.0)
    if distance[0] > distance[1]:
        raise node["distance_m"].error("[at least, at most] with at least <= at most")
    return Camera(
        fps=node["fps"].number(1.0, 120.0), size_px=(size[0].integer(16, 4096), size[1].integer(16, 4096)),
        azimuth_rad=float(np.radians(node["azimuth_deg"].number(-360.0, 360.0))),
        elevation_rad=float(np.radians(node["elevation_deg"].number(-89.0, 89.0))),
        distance_m=(float(distance[0]), float(distance[1])), margin_m=node["margin_m"].number(0.0, 100.0),
        target_height_m=node["target_height_m"].number(-10.0, 10.0), fov_deg=node["fov_deg"].number(5.0, 150.0),
        smoothing_s=node["smoothing_s"].number(0.0, 60.0),
        follow_heading_rad=float(np.radians(node["follow_heading_deg"].number(-360.0, 360.0)))
        if node.has("follow_heading_deg") else None,
        min_figure_px=node["min_figure_px"].number(0.0, 4096.0) if node.has("min_figure_px") else 0.0)


_TILE_M = 6.0  # ER_TINY_RENDERER slows down badly on triangles far larger than the view: big boxes go in tiles
_TILES_PER_BODY = 16  # the most boxes pybullet keeps of one visual shape array (measured: it drops the rest)


def build(client: int, scene: Scene) -> list[int]:
    """Put the scenery into a pybullet world (visual shapes only: nothing collides). Returns the body ids.

    A box's tiles are shapes of a few bodies, up to _TILES_PER_BODY each, not a body each: every body costs
    the physics step time even with nothing to collide (measured: the plain scene's 1,210 one-tile bodies
    took 0.5 ms a step, more than a puppet; ``bench/bench_sim.py`` times the scenery's step).
    """
    import pybullet as pb

    bodies = []
    for box in (scene.ground, *scene.boxes):
        counts = np.maximum(np.ceil(box.size_m[:2] / _TILE_M), 1).astype(int)
        tile = box.size_m / [*counts, 1]
        orientation = pb.getQuaternionFromEuler((0.0, 0.0, box.yaw_rad))
        tiles = [[*((np.array([i, j]) + 0.5) * tile[:2] - box.size_m[:2] / 2), 0.0]
                 for i in range(counts[0]) for j in range(counts[1])]
        for first in range(0, len(tiles), _TILES_PER_BODY):
            chunk = tiles[first:first + _TILES_PER_BODY]
            shape = pb.createVisualShapeArray(shapeTypes=[pb.GEOM_BOX] * len(chunk),
                                              halfExtents=[(tile / 2).tolist()] * len(chunk),
                                              visualFramePositions=chunk, physicsClientId=client)
            body = pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=shape,
                                      basePosition=box.at_m.tolist(), baseOrientation=orientation,
                                      physicsClientId=client)
            pb.changeVisualShape(body, -1, rgbaColor=box.color, physicsClientId=client)
            bodies.append(body)
    return bodies
