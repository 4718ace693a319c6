"""How an agent performs its actions (paper §3.3): the ``manner`` entries of ``configs/actions.yaml``.

"The agent model parameters affect the style of the subconscious actions": a sad head
scratch is slower and smaller than an angry one. Per action, two factors of an agent's
parameters, log-linear like the rates of ``modulation.yaml``:

    speed     = exp(sum_p speed_weight[p] * parameter[p])      how fast the motion goes
    amplitude = exp(sum_p amplitude_weight[p] * parameter[p])  how far it goes

A weight w multiplies the factor by e**w when its parameter is at 1 (w = 0.69 doubles it,
w = -0.69 halves it); both factors stay positive and the effects of several parameters
multiply. The animation system (§4.2) takes them when the action starts and divides the
motion's times by the speed (hand key period, gaze shifts, the blend in and out) and
multiplies its extent by the amplitude (held head and torso angles, the range of random
glances, the spread of the hand keys' goals about their mean).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.base.config import Node
from .agent import PARAMETERS, parameter_weights

WEIGHT_LIMIT = 3.0  # |weight| at most: one parameter changes a factor by e**3 (20x) at most


@dataclass(frozen=True, eq=False)
class Manner:
    weights: np.ndarray  # (2, n_parameters): the speed row, then the amplitude row; columns agent.PARAMETERS

    def factors(self, params: np.ndarray) -> np.ndarray:
        """Speed and amplitude factors (..., 2), dimensionless and > 0, of agent parameters (..., n_parameters)."""
        return np.exp(params @ self.weights.T)


PLAIN = Manner(np.zeros((2, len(PARAMETERS))))  # every agent alike: both factors 1


def read_manner(node: Node, base: Manner = PLAIN) -> Manner:
    """A ``{speed: {parameter: weight}, amplitude: {parameter: weight}}`` mapping over ``base``: each of
    speed and amplitude that is given replaces base's whole mapping (parameters it leaves out weigh 0).
    Raises ConfigError naming an unknown key or parameter, or a weight that is not a number in
    [-WEIGHT_LIMIT, WEIGHT_LIMIT]."""
    rows = ("speed", "amplitude")
    given = node.mapping(allowed=rows)
    read = parameter_weights(node, rows, -WEIGHT_LIMIT, WEIGHT_LIMIT)
    return Manner(np.where(np.array([key in given for key in rows])[:, None], read, base.weights))
