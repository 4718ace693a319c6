"""The tick (DESIGN.md): the only place that wires the runtime's modules together.

    AgentModel.update -> Modulation.rates -> StochasticBehavior.sample -> queues
    -> ActionExecution.step -> Animation.pose -> Backend.write/advance/read -> trace

n agents advance together as numpy arrays; per-agent Python runs only on events.
Time is simulated (tick k is at k * period_s); with ``realtime`` the loop waits
for drift-free wall-clock deadlines and counts overruns, skipping missed ticks
rather than bursting to catch up (sampling is exact for any dt, so a long tick
stays statistically correct).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

import runtime

from runtime.behaviour.agent import AgentModel
from runtime.body.animation import Animation, BodyAnimation
from runtime.behaviour.stochastic import StochasticBehavior
from runtime.behaviour.catalog import Catalog
from runtime.behaviour.distribution import Distribution
from runtime.base.errors import AmbleError
from runtime.behaviour.execution import ActionExecution
from runtime.behaviour.modulation import Modulation
from runtime.output.samples import JointRecorder
from runtime.behaviour.par import Event, EventKind, QueueName
from runtime.behaviour.resources import Resource
from runtime.behaviour.script import PlannedAction
from runtime.output.trace import TraceWriter

_FLUSH_EVERY_S = 0.5  # wall-clock seconds between trace flushes (the contract is at most 1 s)


@dataclass
class Stats:
    ticks: int = 0
    overruns: int = 0  # real-time ticks that started a whole period or more late


def default_animation(catalog: Catalog, agents: AgentModel, rng: np.random.Generator,
                      objects: dict[str, np.ndarray] | None = None, start_m: np.ndarray | None = None,
                      heading_rad: np.ndarray | None = None) -> BodyAnimation:
    """The animation system on the shipped puppet skeleton, styles and motions.

    objects: name -> world point (3,) that look-around can target; start_m (n_agents, 3) and
    heading_rad (n_agents,): where each agent starts walking (a scene's placement).
    """
    from runtime.body.motion import load_motions
    from runtime.body.skeleton import load_body
    from runtime.body.style import load_styles

    skeleton = load_body()
    return BodyAnimation(skeleton, load_styles(), load_motions(catalog, skeleton), catalog, agents, rng,
                         objects=objects, start_m=start_m, heading_rad=heading_rad)


class Runtime:
    """n agents, their queues and their body, advanced one tick at a time."""

    def __init__(self, catalog: Catalog, distribution: Distribution, modulation: Modulation,
                 agents: AgentModel, rng: np.random.Generator, rate_hz: float, *,
                 individual: bool = True, backend: object = None, animation: Animation | None = None,
                 script: Sequence[PlannedAction] = (),
                 objects: dict[str, np.ndarray] | None = None, start_m: np.ndarray | None = None,
                 heading_rad: np.ndarray | None = None) -> None:
        if rate_hz <= 0:
            raise AmbleError(f"tick rate must be positive, got {rate_hz!r} Hz")
        self.catalog, self.distribution, self.modulation, self.agents = catalog, distribution, modulation, agents
        self.rng = rng
        self.period_s = 1.0 / rate_hz
        self.base_rates_hz = distribution.individual_rates(agents.n, rng, individual)  # (n_agents, n_actions)
        # A scene's objects are what looking actions target.
        self.behavior = StochasticBehavior(catalog, distribution, tuple(objects or ()))
        self.execution = ActionExecution(agents.n)
        self.animation = animation or default_animation(catalog, agents, rng, objects, start_m, heading_rad)
        self.backend = backend
        self.trace: TraceWriter | None = None
        self.recorder: JointRecorder | None = None
        self.stats = Stats()
        self._lost = Resource(0)  # resources of body joints that are quarantined or faulted
        self._script = list(script)
        self._k = 0

    @property
    def t_s(self) -> float:
        return self._k * self.period_s

    def rates_hz(self) -> np.ndarray:
        """Current modulated rates (n_agents, n_actions), events/s."""
        return self.modulation.rates(self.base_rates_hz, self.agents.params)

    def header(self, seed: int, backend: str) -> dict[str, object]:
        """The trace header: what a reader needs to judge the run's counts."""
        return {
            "amble": runtime.__version__, "seed": seed, "rate_hz": 1.0 / self.period_s, "backend": backend,
            "n_agents": self.agents.n, "presets": self.agents.presets, "actions": list(self.catalog.names),
            "illustrative": self.distribution.illustrative, "distribution": self.distribution.as_header(),
            "initial_rates_hz": dict(zip(self.catalog.names, self.rates_hz().sum(axis=0).round(9).tolist())),
        }

    def plan(self, agent: int, action: str, duration_s: float | None = None, hand: Resource | None = None) -> Event:
        """Queue a planned action now (the Python API for the planned queue)."""
        if action not in self.catalog.names:
            raise AmbleError(f"unknown action {action!r}; valid: {', '.join(self.catalog.names)}")
        self.agents.check_agent(agent)
        index = self.catalog.index(action)
        if duration_s is None:
            duration_s = float(self.distribution.durations(np.array([index]), self.rng)[0])
        par = self.behavior.make_par(agent, index, QueueName.PLANNED, duration_s, self.t_s,
                                     bool(self.agents.dominant_right[agent]), 1.0, 0.0, hand=hand)
        return self.execution.submit(par)

    def tick(self, steps: int = 1) -> list[Event]:
        """Advance by ``steps`` periods as one tick. Returns this tick's events."""
        self._k += steps
        dt_s, t_s = steps * self.period_s, self.t_s
        self.agents.update(dt_s)
        rates = self.rates_hz()
        events: list[Event] = []
        for par in self.behavior.sample(rates, dt_s, t_s, self.rng, self.agents.dominant_right,
                                        self.agents.handedness):
            events.append(Event(t_s, EventKind.SAMPLED, par))
            events.append(self.execution.submit(par))
        while self._script and self._script[0].at_s <= t_s:
            p = self._script.pop(0)
            events.append(self.plan(p.agent, self.catalog.names[p.action], p.duration_s, p.hand))
        new = self.execution.step(t_s)
        for e in new:
            if e.kind is EventKind.STARTED:
                self.animation.start(e.par)
                self.agents.on_started(e.par.agent, self.catalog.actions[e.par.action])
        events += new
        targets_rad, completed = self.animation.pose(t_s, dt_s)
        for par in completed:
            events.append(self.execution.finish(par, t_s))
            self.agents.on_finished(par.agent, self.catalog.actions[par.action])
        measured_rad = None
        if self.backend is not None:
            # A body that walks in a world (the sim puppet) takes the walk's root motion: optional ``set_root``.
            set_root = getattr(self.backend, "set_root", None)
            if set_root is not None:
                set_root(*self.animation.root())
            self.backend.write(targets_rad)
            self.backend.advance(dt_s)
            measured_rad = self.backend.read().position_rad
            self._body_faults(t_s)
        if self.recorder is not None:
            self.recorder.append(t_s, targets_rad, measured_rad, *self.animation.root())
        self.stats.ticks += 1
        if self.trace is not None:
            self.trace.events(events)
        return events

    def _body_faults(self, t_s: float) -> None:
        """A body that can lose joints (a servo rig) says which resources they serve: stop granting
        those (§4.1) until they recover, and trace every fault event."""
        lost = getattr(self.backend, "lost_resources", None)
        if lost is None:
            return
        now = lost()
        if now != self._lost:
            for agent in range(self.agents.n):
                self.execution.enable(agent, self._lost & ~now)
                self.execution.disable(agent, now)
            self._lost = now
        faults = self.backend.fault_events()  # type: ignore[attr-defined]
        if self.trace is not None and faults:
            self.trace.faults(t_s, faults)

    def run(self, seconds: float, realtime: bool = False,
            on_tick: Callable[[Runtime], None] | None = None) -> Stats:
        """Run for ``seconds`` of runtime time; writes the trace summary at the end."""
        n_ticks = int(round(seconds / self.period_s))
        start = last_flush = time.monotonic()
        done = 0
        while done < n_ticks:
            steps = 1
            if realtime:
                due = start + (done + 1) * self.period_s
                now = time.monotonic()
                if now < due:
                    time.sleep(due - now)
                elif now - due >= self.period_s:
                    self.stats.overruns += 1
                    steps = min(1 + int((now - due) / self.period_s), n_ticks - done)
            self.tick(steps)
            done += steps
            if on_tick is not None:
                on_tick(self)
            now = time.monotonic()
            if self.trace is not None and now - last_flush >= _FLUSH_EVERY_S:
                self.trace.flush()
                last_flush = now
        if self.trace is not None:
            self.trace.summary(self.t_s, dict(zip(self.catalog.names, self.behavior.expected.round(6).tolist())),
                               {"ticks": self.stats.ticks, "overruns": self.stats.overruns})
            self.trace.flush()
        return self.stats
