"""The one door into a running Runtime from other threads (``amble serve``: the web panel and the HTTP API).

A command is validated where it arrives, on the caller's thread, against what cannot change while the
runtime runs (the agents, the catalog, the scene's objects, the style table), so a bad request is refused
whole, with the field it names, and nothing reaches the runtime half-applied. A valid command becomes one
closure on a queue that the loop runs between ticks (``drain``): a tick never sees half a change, and the
loop never waits on a client. A caller that needs an answer (a new PAR's id, a state snapshot) waits on a
future the loop completes.

Trace lines fan out to subscribers, each through its own bounded queue: a slow reader loses its oldest
lines (and is told how many), never the loop's time.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from numbers import Real
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from runtime.base.errors import AmbleError
from runtime.behaviour.agent import COLUMN, EMOTIONS, PHYSIOLOGY, ROLES
from runtime.behaviour.par import PAR
from runtime.behaviour.resources import labels
from runtime.behaviour.script import HANDS
from runtime.body.style import CURVE, CURVE_RANGES, GAIT, POSTURE, STYLE_DOFS
from runtime.loop import Runtime
from runtime.output.trace import TraceWriter

SETTABLE = EMOTIONS + PHYSIOLOGY  # agent parameters a client may set; the role sets speaking / listening
Loc = tuple[str | int, ...]


class Invalid(AmbleError):
    """A request that names something that is not there or a value out of range; ``loc`` is the field."""

    def __init__(self, loc: Loc, message: str) -> None:
        super().__init__(f"{'.'.join(map(str, loc))}: {message}")
        self.loc, self.message = loc, message


class NotFound(Invalid):
    """The request is well formed but names nothing that can take it (a PAR that is no longer pending)."""


class Stopped(AmbleError):
    """The runtime has stopped (or did not answer in time): the command was not applied."""


def _unit(loc: Loc, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not 0.0 <= value <= 1.0:
        raise Invalid(loc, f"must be a number in [0, 1], got {value!r}")
    return float(value)


class Subscription:
    """One reader's trace lines, newest ``maxlen`` kept; ``get`` blocks up to ``timeout_s``. ``wake`` (optional)
    is called on the loop's thread when a line arrives for a reader that had none waiting."""

    def __init__(self, control: Control, maxlen: int, wake: Callable[[], None] | None) -> None:
        self._control, self._lines = control, collections.deque(maxlen=maxlen)
        self._ready = threading.Condition()
        self._wake = wake
        self.dropped = 0

    def put(self, line: dict[str, Any]) -> None:
        with self._ready:
            first = not self._lines
            self.dropped += len(self._lines) == self._lines.maxlen
            self._lines.append(line)
            self._ready.notify()
        if first and self._wake is not None:
            self._wake()

    def get(self, timeout_s: float) -> list[dict[str, Any]]:
        """Every line waiting (none after ``timeout_s``)."""
        with self._ready:
            if not self._lines:
                self._ready.wait(timeout_s)
            lines = list(self._lines)
            self._lines.clear()
            return lines

    def close(self) -> None:
        self._control._unsubscribe(self)


class Control:
    """Validated commands for ``rt`` from any thread, applied by the loop between ticks.

    The loop runs ``rt.run(..., on_tick=control.drain, stop=control.stopping.is_set)``.
    """

    def __init__(self, rt: Runtime, backend_name: str, status: Callable[[], str] | None = None,
                 styles_dir: Path | None = None, answer_timeout_s: float = 5.0) -> None:
        self.rt, self.backend_name, self.status = rt, backend_name, status
        self.styles_dir = styles_dir  # where saved styles go (None: saving is refused)
        self.stopping = threading.Event()
        self._timeout_s = answer_timeout_s
        self._inbox: collections.deque[tuple[Callable[[], Any], Future[Any]]] = collections.deque()
        self._subscribers: list[Subscription] = []
        self._lock = threading.Lock()
        self.actions = rt.behaviour.catalog.names
        self.objects = rt.behaviour.sampler.environment
        self.n_agents = rt.agents.n
        styles = getattr(rt.animation, "styles", None)  # None: a runtime without a walk (no styles)
        self.style_names: tuple[str, ...] = styles.names if styles is not None else ()
        if rt.trace is not None:
            self.watch(rt.trace)

    # -- the loop's side -----------------------------------------------------------------------------
    def drain(self, rt: Runtime | None = None) -> None:
        """Run every queued command (on the loop's thread, between ticks); an error goes to its caller."""
        while self._inbox:
            command, future = self._inbox.popleft()
            if not future.set_running_or_notify_cancel():
                continue  # its caller gave up waiting: it is not applied
            try:
                future.set_result(command())
            except Exception as exc:  # noqa: BLE001 -- handed to the caller, who reports it
                future.set_exception(exc)

    def close(self) -> None:
        """The loop has ended: refuse what is still queued."""
        self.stopping.set()
        while self._inbox:
            _, future = self._inbox.popleft()
            if future.set_running_or_notify_cancel():
                future.set_exception(Stopped("the runtime has stopped"))

    def watch(self, trace: TraceWriter) -> None:
        """Hand every line ``trace`` writes to the subscribers."""
        trace.listeners.append(self._publish)

    def _publish(self, line: dict[str, Any]) -> None:
        with self._lock:
            for subscriber in self._subscribers:
                subscriber.put(line)

    # -- any thread ----------------------------------------------------------------------------------
    def _call(self, command: Callable[[], Any]) -> Any:
        """Queue ``command`` for the loop and wait for its result."""
        if self.stopping.is_set():
            raise Stopped("the runtime is stopping: nothing more is applied")
        future: Future[Any] = Future()
        self._inbox.append((command, future))
        try:
            return future.result(self._timeout_s)
        except FutureTimeout:
            if future.cancel():
                raise Stopped(f"the runtime did not take the command within {self._timeout_s:g} s; "
                              "it was not applied") from None
            return future.result()  # the loop took it just now: wait for it to finish

    def subscribe(self, maxlen: int = 2000, wake: Callable[[], None] | None = None) -> Subscription:
        subscription = Subscription(self, maxlen, wake)
        with self._lock:
            self._subscribers.append(subscription)
        return subscription

    def _unsubscribe(self, subscription: Subscription) -> None:
        with self._lock:
            if subscription in self._subscribers:
                self._subscribers.remove(subscription)

    def stop(self) -> None:
        """End the run after the current tick (the body then eases to rest and, on a rig, torque goes off)."""
        self.stopping.set()

    def agent(self, agent: object, loc: Loc = ("agent",)) -> int:
        if isinstance(agent, bool) or not isinstance(agent, int | np.integer) or not 0 <= agent < self.n_agents:
            raise Invalid(loc, f"no agent {agent!r}: this run has agents 0..{self.n_agents - 1}")
        return int(agent)

    def state(self, agents: Sequence[int] | None = None) -> dict[str, Any]:
        """Time, run statistics, the body's status and, per agent, its parameters, rates and actions."""
        rows = range(self.n_agents) if agents is None else [self.agent(a) for a in agents]
        return self._call(lambda: self._snapshot(rows))

    def update(self, agent: int, params: Mapping[str, object] | None = None, role: str | None = None,
               dominant: str | None = None, handedness: object = None) -> dict[str, Any]:
        """Set some of one agent's parameters at once (all or none); returns its new state."""
        agent = self.agent(agent)
        values = {}
        if params is not None:
            if not isinstance(params, Mapping):
                raise Invalid(("params",), "must be an object of parameter names to numbers")
            for name, value in params.items():
                if name not in SETTABLE:
                    raise Invalid(("params", name), f"no agent parameter {name!r}; valid: {', '.join(SETTABLE)} "
                                                    "(the role is set by role)")
                values[name] = _unit(("params", name), value)
        if role is not None and role not in ROLES:
            raise Invalid(("role",), f"no role {role!r}; valid: {', '.join(ROLES)}")
        if dominant is not None and dominant not in HANDS:
            raise Invalid(("dominant",), f"no hand {dominant!r}; valid: {', '.join(HANDS)}")
        degree = None if handedness is None else _unit(("handedness",), handedness)

        def apply() -> dict[str, Any]:
            model = self.rt.agents
            for name, value in values.items():
                model.params[agent, COLUMN[name]] = value
            if role is not None:
                model.set(agent, "role", role)
            if dominant is not None:
                model.dominant_right[agent] = dominant == "right"
            if degree is not None:
                model.handedness[agent] = degree
            return self._agent(agent, self.rt.rates_hz()[agent])
        return self._call(apply)

    def plan(self, agent: int, action: str, duration_s: object = None, hand: str | None = None,
             target: str | None = None) -> dict[str, Any]:
        """Queue a planned action for one agent; returns the new PAR as the state shows it."""
        agent = self.agent(agent)
        if action not in self.actions:
            raise Invalid(("action",), f"no action {action!r}; valid: {', '.join(self.actions)}")
        if duration_s is not None and (isinstance(duration_s, bool) or not isinstance(duration_s, Real)
                                       or not 0 < duration_s <= 600):
            raise Invalid(("duration_s",), f"must be a number of seconds in (0, 600], or absent (drawn from the "
                                           f"observed distribution), got {duration_s!r}")
        if hand is not None and hand not in HANDS:
            raise Invalid(("hand",), f"no hand {hand!r}; valid: {', '.join(HANDS)}")
        if target is not None:
            looks = self.rt.behaviour.catalog.actions[self.actions.index(action)].looks
            if not looks or target not in self.objects:
                where = ("the scene has no objects" if not self.objects else
                         f"{action} looks at nothing" if not looks else f"the scene's: {', '.join(self.objects)}")
                raise Invalid(("object",), f"{action} cannot look at {target!r}: {where}")

        def apply() -> dict[str, Any]:
            event = self.rt.plan(agent, action, None if duration_s is None else float(duration_s),
                                 None if hand is None else HANDS[hand], target)
            return self._par(event.par, self.rt.t_s)
        return self._call(apply)

    def cancel(self, agent: int, par_id: object) -> None:
        """Withdraw a planned PAR that still waits; NotFound when it is not waiting (started, ended, unknown)."""
        agent = self.agent(agent)
        if isinstance(par_id, bool) or not isinstance(par_id, int):
            raise Invalid(("par",), f"must be a PAR id (an integer), got {par_id!r}")

        def apply() -> None:
            waiting = next((p for p in self.rt.execution.pending[agent] if p.id == par_id), None)
            if waiting is None or waiting.queue.value != "planned":
                raise NotFound(("par",), f"agent {agent} has no pending planned action {par_id}: it started, "
                                         "ended, was given up, or never was")
            self.rt.cancel(agent, par_id)
        self._call(apply)

    # -- the style tuner -----------------------------------------------------------------------------
    def style(self, name: str) -> dict[str, dict[str, float]]:
        """One style's 11 curves as {dof: {A, a, b, p, B}}."""
        index = self._style_index(name)
        curves = self._call(lambda: self._styles_now().curves[index].copy())
        return {dof: dict(zip(CURVE, map(float, row))) for dof, row in zip(STYLE_DOFS, curves)}

    def tune(self, name: str, curves: Mapping[str, Mapping[str, object]]) -> dict[str, dict[str, float]]:
        """Change some curve parameters of one style, live (every agent walking in it); returns the style."""
        index = self._style_index(name)
        if not isinstance(curves, Mapping):
            raise Invalid(("curves",), "must be an object {dof: {A, a, b, p, B}}")
        changes = []
        for dof, row in curves.items():
            if dof not in STYLE_DOFS:
                raise Invalid(("curves", dof), f"no style DOF {dof!r}; valid: {', '.join(STYLE_DOFS)}")
            if not isinstance(row, Mapping):
                raise Invalid(("curves", dof), "must be an object {A, a, b, p, B}")
            for key, value in row.items():
                if key not in CURVE:
                    raise Invalid(("curves", dof, key), f"no curve parameter {key!r}; valid: {', '.join(CURVE)}")
                lo, hi = CURVE_RANGES[key]
                if isinstance(value, bool) or not isinstance(value, Real) or not lo <= value <= hi:
                    raise Invalid(("curves", dof, key), f"must be a number in [{lo:g}, {hi:g}], got {value!r}")
                changes.append((STYLE_DOFS.index(dof), CURVE.index(key), float(value)))

        def apply() -> None:
            table = self._styles_now().curves.copy()
            for d, k, value in changes:
                table[index, d, k] = value
            self.rt.animation.set_curves(table)  # type: ignore[attr-defined]
        self._call(apply)
        return self.style(name)

    def save_style(self, name: str, as_name: str) -> Path:
        """Write style ``name`` as it now is to ``styles_dir/as_name.yaml``, a file ``amble check`` accepts."""
        index = self._style_index(name)
        if not isinstance(as_name, str) or not as_name.replace("_", "").replace("-", "").isalnum() \
                or len(as_name) > 64:
            raise Invalid(("as",), f"a style name is letters, digits, - and _ (at most 64), got {as_name!r}")
        if self.styles_dir is None:
            raise Invalid(("as",), "this server saves no styles: start amble serve with --styles-dir DIR")
        styles = self._call(self._styles_now)
        doc = {"gait": dict(zip(GAIT, styles.gait[index].round(6).tolist())),
               "posture": dict(zip(POSTURE, styles.posture[index].round(6).tolist())),
               "dofs": {dof: dict(zip(CURVE, row.round(6).tolist())) for dof, row in
                        zip(STYLE_DOFS, styles.curves[index])}}
        path = self.styles_dir / f"{as_name}.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"# walking style saved by amble serve from {name}\n" + yaml.safe_dump(doc, sort_keys=False))
        return path

    def _style_index(self, name: object) -> int:
        if not self.style_names:
            raise Invalid(("style",), "this runtime animates no walk: it has no styles to tune")
        if name not in self.style_names:
            raise Invalid(("style",), f"no style {name!r}; valid: {', '.join(self.style_names)}")
        return self.style_names.index(name)  # type: ignore[arg-type]

    def _styles_now(self) -> Any:
        return self.rt.animation.styles  # type: ignore[attr-defined]

    # -- snapshots (on the loop's thread) ------------------------------------------------------------
    def _snapshot(self, rows: Sequence[int] | range) -> dict[str, Any]:
        rt = self.rt
        rates = rt.rates_hz()
        body: dict[str, Any] = {"name": self.backend_name}
        if self.status is not None:
            body["status"] = self.status()
        return {"t_s": round(rt.t_s, 6), "rate_hz": 1.0 / rt.period_s, "ticks": rt.stats.ticks,
                "overruns": rt.stats.overruns, "actions": list(self.actions), "objects": list(self.objects),
                "backend": body, "agents": [self._agent(a, rates[a]) for a in rows]}

    def _agent(self, agent: int, rates_hz: np.ndarray) -> dict[str, Any]:
        model, execution, t_s = self.rt.agents, self.rt.execution, self.rt.t_s
        params = model.params[agent]
        role = next((r for r in ("speaking", "listening") if params[COLUMN[r]]), "walking")
        return {"agent": agent, "preset": model.presets[agent],
                "params": {name: round(float(params[COLUMN[name]]), 6) for name in SETTABLE},
                "role": role, "dominant": "right" if model.dominant_right[agent] else "left",
                "handedness": round(float(model.handedness[agent]), 6),
                "rates_hz": dict(zip(self.actions, rates_hz.round(9).tolist())),
                "running": [self._par(p, t_s) for p in execution.running[agent]],
                "pending": [self._par(p, t_s) for p in execution.pending[agent]]}

    def _par(self, par: PAR, t_s: float) -> dict[str, Any]:
        out = {"par": par.id, "action": self.actions[par.action], "queue": par.queue.value,
               "priority": round(par.priority, 4), "urgency": round(par.urgency_per_s * (t_s - par.queued_s), 4),
               "queued_s": round(par.queued_s, 6), "duration_s": round(par.duration_s, 4)}
        if par.granted:
            out |= {"resources": labels(par.granted), "started_s": round(par.started_s, 6)}
        else:
            out |= {"resources": labels(par.alternatives[0]),
                    "gives_up_in_s": round(par.queued_s + par.patience_s - t_s, 4)}
        if par.objects:
            out["objects"] = list(par.objects)
        return out
