"""How agent parameters scale each action's rate (paper §3.3), ``configs/modulation.yaml``.

Log-linear: ``rate = base * exp(sum_p weight[action, p] * parameter[p])``. Every
rate stays positive, effects of several parameters multiply (they compose), and a
weight reads as "at full strength this parameter multiplies the rate by e**w".
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.base import config
from .agent import parameter_weights
from .catalog import Catalog


@dataclass(frozen=True)
class Modulation:
    weights: np.ndarray  # (n_actions, n_parameters), columns in agent.PARAMETERS order

    def rates(self, base_hz: np.ndarray, params: np.ndarray) -> np.ndarray:
        """Modulated rates (n_agents, n_actions) in events/s from personal base rates
        ``base_hz`` (n_agents, n_actions) and agent parameters (n_agents, n_parameters)."""
        return base_hz * np.exp(params @ self.weights.T)


def load_modulation(catalog: Catalog, path: str | Path | None = None) -> Modulation:
    """Read the weights; unknown actions or parameters are ConfigErrors naming the valid ones."""
    root = config.load(path or config.find("modulation.yaml"))
    root.mapping(allowed=("weights",))
    return Modulation(parameter_weights(root["weights"], catalog.names))
