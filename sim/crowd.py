"""The crowd (docs/architecture.md, "The crowd"): JuPedSim navigates the pedestrians, the walk carries them.

A scene's ``crowd`` section (``configs/scenes/sidewalk.yaml``) gives the walkable area, its
ends (where people come in and where they leave) and the presets newcomers are drawn from.
Each pedestrian is an agent of JuPedSim's pedestrian-dynamics simulation heading for the
exit at another end; its desired speed is the pace its body walks at of its own accord
(sad slower, happy faster, tired slower). Each tick the JuPedSim agent moves, and the body's
walk is steered after it (``Runtime.steer``: speed and turn rate), so feet stay planted while
a body turns, slows and overtakes. The JuPedSim agent waits for its body when it gets ahead
(its desired speed falls with the lead), so the two stay together and JuPedSim's model
keeps the bodies apart. A pedestrian who reaches an exit leaves; its slot is taken at once
by a newcomer at an end's entrance, where there is room (``Steering.entered``), so the
crowd keeps its number of people on the walkway for as long as the run goes on. Until an
entrance has room (rarely more than a tick) the one who left walks on, off the end of the
walkway, out of everyone's way.

Reading the config needs shapely (to check the polygons), not JuPedSim; ``open`` imports
JuPedSim.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.base.config import Node
from runtime.base.errors import AmbleError
from runtime.behaviour.agent import Preset, load_preset
from runtime.body.navigation import Newcomer, Steering
from runtime.body.skeleton import wrap_angle

MODELS = ("anticipation_velocity", "collision_free_speed")
_SPAWN_TRIES = 8   # random points tried on an entrance before the next end is tried
_STILL_M_S = 0.05  # a navigation velocity slower than this gives no heading


@dataclass(frozen=True)
class End:
    name: str
    enter_m: np.ndarray  # (2, 2) the segment newcomers appear on, world m
    exit_m: np.ndarray   # (k, 2) the polygon where people leave
    share: float         # of the newcomers who come in here


@dataclass(frozen=True)
class Follow:
    """How a body is steered after its JuPedSim agent (the ``follow`` block)."""

    position_gain_s: float  # s; a lag of d metres along the way adds d / this to the speed
    aim_ahead_s: float      # s; the heading aims at where the agent will be this much later
    turn_time_s: float      # s; a heading error of e rad asks for e / this rad/s
    lead_m: float           # m; the agent walks freely while at most this far ahead of its body
    hold_m: float           # m; ... and stops when lead_m + this ahead
    turning_pace: float     # while its body turns, the agent walks at cos(heading error) of its pace, at least this


@dataclass(frozen=True)
class CrowdConfig:
    model: str
    walkable_m: np.ndarray  # (k, 2) polygon
    radius_m: float
    time_gap_s: float
    reaction_time_s: float  # anticipation model: how quickly a pedestrian's direction follows its wish
    clearance_m: float      # a newcomer appears no closer than 2 radii + this to anyone
    start_spacing_m: float  # the first people stand at least this far apart
    ends: tuple[End, ...]
    mix: tuple[Preset, ...]
    mix_weights: np.ndarray
    follow: Follow


def load_crowd(node: Node) -> CrowdConfig:
    """Read a scene's ``crowd`` section; ConfigError names a bad polygon, an end outside the walkable area,
    an exit no one can reach, or an unknown preset."""
    from shapely.geometry import LineString, Polygon

    node.mapping(allowed=("model", "walkable", "radius_m", "time_gap_s", "reaction_time_s", "clearance_m",
                          "start_spacing_m", "ends", "mix", "follow"))
    walkable = _points(node["walkable"], 3)
    area = Polygon(walkable)
    if not area.is_valid or area.area <= 0:
        raise node["walkable"].error("a simple polygon (its edges do not cross) of [x, y] points with an area")
    radius = node["radius_m"].number(0.05, 1.0)
    ends = []
    for name, end in node["ends"].items():
        end.mapping(allowed=("enter", "exit", "share"))
        enter = _points(end["enter"], 2, exactly=True)
        if not area.buffer(1e-9).contains(LineString(enter).buffer(radius)):
            raise end["enter"].error(f"a segment inside the walkable area, at least radius_m ({radius:g} m) "
                                     f"from its edge", enter.tolist())
        exit_m = _points(end["exit"], 3)
        reachable = Polygon(exit_m).intersection(area) if Polygon(exit_m).is_valid else None
        if reachable is None or reachable.area <= 0:
            raise end["exit"].error("a polygon that overlaps the walkable area (or no one can reach this exit)",
                                    exit_m.tolist())
        ends.append(End(name, enter, np.array(reachable.exterior.coords[:-1]), end["share"].number(0.0)))
    if len(ends) < 2:
        raise node["ends"].error("at least two ends (people come in at one and leave at another)")
    if sum(e.share for e in ends) <= 0:
        raise node["ends"].error("ends whose shares add up to more than 0")
    mix = node["mix"].mapping()
    if not mix:
        raise node["mix"].error("at least one preset with a weight, e.g. {neutral: 1}")
    weights = np.array([w.number(0.0) for w in mix.values()])
    if weights.sum() <= 0:
        raise node["mix"].error("weights that add up to more than 0")
    presets = tuple(load_preset(name) for name in mix)
    f = node["follow"]
    f.mapping(allowed=("position_gain_s", "aim_ahead_s", "turn_time_s", "lead_m", "hold_m", "turning_pace"))
    follow = Follow(*(f[k].number(0.0, 10.0, lo_open=True)
                      for k in ("position_gain_s", "aim_ahead_s", "turn_time_s", "lead_m", "hold_m")),
                    f["turning_pace"].number(0.0, 1.0))
    return CrowdConfig(node["model"].string(MODELS), walkable, radius, node["time_gap_s"].number(0.1, 10.0),
                       node["reaction_time_s"].number(0.01, 10.0), node["clearance_m"].number(0.0, 5.0),
                       node["start_spacing_m"].number(0.0, 100.0), tuple(ends), presets, weights / weights.sum(), follow)


def _points(node: Node, least: int, exactly: bool = False) -> np.ndarray:
    items = node.seq()
    if len(items) < least or (exactly and len(items) != least):
        raise node.error(f"{'exactly' if exactly else 'at least'} {least} [x, y] points in metres")
    return np.array([p.numbers(2, -1e4, 1e4, "[x, y] in metres") for p in items])


def _jupedsim():  # noqa: ANN202 - the module
    try:
        import jupedsim
    except ImportError:
        raise AmbleError("this scene's crowd is navigated by JuPedSim, which is not installed: run "
                         "`pip install --no-deps jupedsim==1.4.2` (make demo and make test install it)") from None
    return jupedsim


class Crowd:
    """The Navigation of a scene's crowd (``runtime.body.navigation``): JuPedSim agents, one per slot."""

    def __init__(self, cfg: CrowdConfig, n_agents: int, slots_m: np.ndarray, slot_heading_rad: np.ndarray) -> None:
        self.cfg, self.n = cfg, n_agents
        self._slots_m, self._slot_heading = slots_m, slot_heading_rad
        self._exit = np.zeros(n_agents, dtype=int)  # each person's end of leaving
        self._sim = None
        self._id = np.full(n_agents, -1)  # JuPedSim agent of each slot (-1: waiting to take a newcomer)
        self._slot: dict[int, int] = {}
        self._at = np.zeros((n_agents, 2))  # JuPedSim's positions
        self._seed = 0
        self._error = np.zeros(n_agents)  # each body's heading error toward its agent, the last tick

    # -- before the run ---------------------------------------------------------------------------
    def placement(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Where the first people stand (n, 3) m and face (n,): the scene's start slots first, the rest
        spread along the walkable area, each heading for an exit."""
        from shapely.geometry import Point, Polygon

        area = Polygon(self.cfg.walkable_m)
        for end in self.cfg.ends:  # nobody starts where people leave
            area = area.difference(Polygon(end.exit_m))
        lo, hi = self.cfg.walkable_m.min(axis=0), self.cfg.walkable_m.max(axis=0)
        gap = max(2 * self.cfg.radius_m + self.cfg.clearance_m, self.cfg.start_spacing_m)
        self._seed = int(rng.integers(2**63))
        at, heading = [], []
        for k in range(self.n):
            if k < len(self._slots_m):
                p, h = self._slots_m[k], float(self._slot_heading[k])
                ahead = [(self._centre(e) - p) @ (np.cos(h), np.sin(h)) for e in range(len(self.cfg.ends))]
                self._exit[k] = int(np.argmax(ahead))
            else:
                for _ in range(1000):
                    p = rng.uniform(lo, hi)
                    if area.buffer(-self.cfg.radius_m).contains(Point(p)) and \
                            all(np.hypot(*(p - q)) >= gap for q in at):
                        break
                else:
                    raise AmbleError(f"the scene's walkable area has no room for {self.n} pedestrians "
                                     f"{gap:g} m apart: ask for fewer agents (--agents)")
                self._exit[k] = self._draw_end(rng)
                d = self._centre(self._exit[k]) - p
                h = float(np.arctan2(d[1], d[0]))
            at.append(np.asarray(p, dtype=float))
            heading.append(h)
        return np.column_stack([np.array(at), np.zeros(self.n)]), np.array(heading)

    def _centre(self, end: int) -> np.ndarray:
        return self.cfg.ends[end].exit_m.mean(axis=0)

    def _draw_end(self, rng: np.random.Generator) -> int:
        return int(rng.choice(len(self.cfg.ends), p=np.array([e.share for e in self.cfg.ends]) /
                              sum(e.share for e in self.cfg.ends)))

    # -- the run ----------------------------------------------------------------------------------
    def open(self, dt_s: float, root_xy: np.ndarray, heading_rad: np.ndarray) -> None:
        jps = _jupedsim()
        cfg = self.cfg
        # The anticipation model draws random numbers of its own: seeded here, so a seed repeats a run.
        model = jps.AnticipationVelocityModel(rng_seed=self._seed) if cfg.model == "anticipation_velocity" else \
            jps.CollisionFreeSpeedModel()
        self._params = jps.AnticipationVelocityModelAgentParameters if cfg.model == "anticipation_velocity" else \
            jps.CollisionFreeSpeedModelAgentParameters
        self._sim = jps.Simulation(model=model, geometry=[tuple(p) for p in cfg.walkable_m], dt=dt_s)
        self._dt_s = dt_s
        self._stages = [self._sim.add_exit_stage([tuple(p) for p in end.exit_m]) for end in cfg.ends]
        self._journeys = [self._sim.add_journey(jps.JourneyDescription([s])) for s in self._stages]
        for k in range(self.n):
            self._add(k, root_xy[k])

    def _add(self, agent: int, at_m: np.ndarray) -> None:
        end = self._exit[agent]
        extra = {"reaction_time": self.cfg.reaction_time_s} if self.cfg.model == "anticipation_velocity" else {}
        i = self._sim.add_agent(self._params(position=(float(at_m[0]), float(at_m[1])),
                                             journey_id=self._journeys[end], stage_id=self._stages[end],
                                             radius=self.cfg.radius_m, time_gap=self.cfg.time_gap_s, **extra))
        self._id[agent], self._slot[i], self._at[agent] = i, int(agent), at_m

    def step(self, dt_s: float, root_xy: np.ndarray, heading_rad: np.ndarray, pace_m_s: np.ndarray,
             rng: np.random.Generator) -> Steering:
        if self._sim is None:
            raise AmbleError("the crowd is not open (Runtime.open opens it)")
        f = self.cfg.follow
        fwd = np.column_stack([np.cos(heading_rad), np.sin(heading_rad)])
        lead = np.einsum("ni,ni->n", self._at - root_xy, fwd)  # the JuPedSim agent waits when ahead of its body
        # ... and while its body turns toward it (the last tick's heading error), so that it does not sidestep
        # faster than a body can follow: the others avoid where the body is, not only where the agent went.
        hold = np.clip(1.0 - (lead - f.lead_m) / f.hold_m, 0.0, 1.0) * np.clip(np.cos(self._error), f.turning_pace,
                                                                               1.0)
        for agent in np.flatnonzero(~self.waiting):
            if pace_m_s[agent] > 0:  # 0 before the walk's first tick: JuPedSim's default pace meanwhile
                self._sim.agent(int(self._id[agent])).model.desired_speed = float(pace_m_s[agent] * hold[agent])
        before = self._at.copy()
        self._sim.iterate(max(1, round(dt_s / self._dt_s)))
        live = {a.id: a.position for a in self._sim.agents()}
        left = [self._slot.pop(i) for i in [i for i in self._slot if i not in live]]  # reached their exit
        self._id[left] = -1
        for i, agent in self._slot.items():
            self._at[agent] = live[i]
        velocity = (self._at - before) / dt_s
        entered = self._newcomers(root_xy, rng)
        # The body walks after its agent: along the way at the agent's speed plus the lag over position_gain_s,
        # turning toward where the agent will be aim_ahead_s from now.
        lag = self._at - root_xy
        aim = lag + velocity * f.aim_ahead_s
        far = np.hypot(aim[:, 0], aim[:, 1]) > _STILL_M_S * f.aim_ahead_s
        error = np.where(far, wrap_angle(np.arctan2(aim[:, 1], aim[:, 0]) - heading_rad), 0.0)
        along = np.hypot(velocity[:, 0], velocity[:, 1]) * np.maximum(np.cos(error), 0.0)
        speed = np.maximum(along + np.einsum("ni,ni->n", lag, fwd) / f.position_gain_s, 0.0)
        turn = error / f.turn_time_s
        self._error = error
        waiting = self.waiting  # who left walks on, off the end of the walkway, till a newcomer takes the slot
        speed[waiting], turn[waiting] = np.nan, 0.0
        for c in entered:
            speed[c.agent], turn[c.agent] = 0.0, 0.0
        return Steering(speed, turn, tuple(left), tuple(entered))

    @property
    def at_m(self) -> np.ndarray:
        """(n, 2) where each slot's JuPedSim agent is (a copy)."""
        return self._at.copy()

    @property
    def waiting(self) -> np.ndarray:
        """(n,) the slots that hold no one now: their person left and no entrance had room yet."""
        return self._id < 0

    def _newcomers(self, root_xy: np.ndarray, rng: np.random.Generator) -> list[Newcomer]:
        """A newcomer for every empty slot, at an entrance with room (a slot finding none waits a tick)."""
        cfg = self.cfg
        out = []
        gap = 2 * cfg.radius_m + cfg.clearance_m
        for agent in np.flatnonzero(self.waiting):
            others = np.vstack([self._at[~self.waiting], np.delete(root_xy, agent, axis=0)])
            start = self._draw_end(rng)
            for end in [start, *(e for e in range(len(cfg.ends)) if e != start)]:
                a, b = cfg.ends[end].enter_m
                spot = next((p for p in a + rng.random((_SPAWN_TRIES, 1)) * (b - a)
                             if (np.hypot(*(others - p).T) >= gap).all()), None)
                if spot is not None:
                    break
            else:
                continue
            exits = [e for e in range(len(cfg.ends)) if e != end]
            shares = np.array([cfg.ends[e].share for e in exits]) + 1e-12
            self._exit[agent] = exits[int(rng.choice(len(exits), p=shares / shares.sum()))]
            self._add(agent, spot)
            d = self._centre(self._exit[agent]) - spot
            preset = cfg.mix[int(rng.choice(len(cfg.mix), p=cfg.mix_weights))]
            out.append(Newcomer(int(agent), preset, spot, float(np.arctan2(d[1], d[0]))))
        return out

    def close(self) -> None:
        self._sim = None
