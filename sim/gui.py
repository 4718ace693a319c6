"""The sim's window (``amble run --gui``): emotion sliders for one agent, read every tick.

The paper's user interface in its simplest form: moving a slider changes that agent's
emotion at once, so its walking style and its action rates follow. The camera of the
window follows the agent.
"""

from __future__ import annotations

from runtime.behaviour.agent import EMOTIONS, AgentModel, COLUMN


class EmotionSliders:
    """The loop's ``on_tick`` in GUI mode: one slider per emotion of ``agent``."""

    def __init__(self, backend: object, agents: AgentModel, agent: int) -> None:
        import pybullet as pb

        self.backend, self.agents, self.agent = backend, agents, agent
        self.client = backend.client  # type: ignore[attr-defined]
        self.sliders = {name: pb.addUserDebugParameter(f"agent {agent} {name}", 0.0, 1.0,
                                                       float(agents.params[agent, COLUMN[name]]),
                                                       physicsClientId=self.client)
                        for name in EMOTIONS}

    def __call__(self, rt: object) -> None:
        import pybullet as pb

        for name, slider in self.sliders.items():
            self.agents.set(self.agent, name, float(pb.readUserDebugParameter(slider, physicsClientId=self.client)))
        root = self.backend.roots_m()[self.agent]  # type: ignore[attr-defined]
        pb.resetDebugVisualizerCamera(3.5, 60.0, -15.0, [float(root[0]), float(root[1]), 0.9],
                                      physicsClientId=self.client)
