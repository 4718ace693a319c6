"""Shared builders for tests: the shipped configs wired into a Runtime."""

from __future__ import annotations

import numpy as np

from runtime.body.animation import TimedAnimation
from runtime.behaviour.agent import AgentModel, load_physiology, load_preset
from runtime.behaviour.catalog import Catalog, load_catalog
from runtime.behaviour.distribution import load_distribution
from runtime.loop import Runtime
from runtime.behaviour.modulation import load_modulation
from runtime.behaviour.par import EventKind


def make_runtime(preset: str, n_agents: int, seed: int, rate_hz: float = 30.0, *,
                 catalog: Catalog | None = None, individual: bool = True, animated: bool = False) -> Runtime:
    """A runtime on the shipped configs; without ``animated`` it drives no joints (fast)."""
    catalog = catalog or load_catalog()
    rng = np.random.default_rng(seed)
    agents = AgentModel.from_presets([load_preset(preset)] * n_agents, rng, load_physiology())
    return Runtime(catalog, load_distribution("default", catalog), load_modulation(catalog), agents, rng, rate_hz,
                   individual=individual, animation=None if animated else TimedAnimation(n_agents))


def count_events(rt: Runtime, seconds: float) -> dict[str, np.ndarray]:
    """Run and count events of each kind per action (catalog order)."""
    counts = {k.value: np.zeros(len(rt.catalog), dtype=np.int64) for k in EventKind}
    for _ in range(int(round(seconds / rt.period_s))):
        for e in rt.tick():
            counts[e.kind.value][e.par.action] += 1
    return counts
