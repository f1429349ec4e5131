"""The guided policy: the published env's reference policy, which follows the paper's guidance.

It keeps the contract every method shares (``masp.core.episode.Policy``): ``reset(env, seed)``, then
``act(observations, infos)``.
"""

from __future__ import annotations

from masp.envs.shuttle.dynamics import target_cell
from masp.envs.shuttle.env import ShuttleParallelEnv


class GuidedPolicy:
    """Follow the env's guidance: the first of forward, left, right that moves; else start a U-turn.

    This is the "guided" policy of the published env's reference traces (docs/published-env.md).
    """

    name = "guided"

    def reset(self, env: ShuttleParallelEnv, seed: int | None = None) -> None:
        if env.config.guidance == "off":
            raise ValueError(
                "the guided policy follows the env's guidance, which this env switches off "
                "(guidance='off'); give it an env with guidance='paper'"
            )
        self.env = env

    def act(self, observations: dict, infos: dict) -> dict[str, int]:
        cfg = self.env.config
        w, h = cfg.grid_size
        actions = {}
        for agent, shuttle in zip(self.env.possible_agents, self.env.world.shuttles):
            if agent not in self.env.agents:
                continue
            chosen = 1  # nothing moves: turning left starts a U-turn
            for action in range(3):
                _, (nx, ny) = target_cell(shuttle, action)
                if 0 <= nx < w and 0 <= ny < h and shuttle.guidance.allows(nx, ny):
                    chosen = action
                    break
            actions[agent] = chosen
        return actions
