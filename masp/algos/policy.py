"""The interface every method shares, and the simplest policies.

A policy is reset with the env it will drive (planners read the env's world; learned policies only
need its spaces) and maps the observations of a step to one action per live shuttle:

    policy.reset(env, seed)
    actions = policy.act(observations, infos)

Planners steer with the env's path follower, ``masp.envs.shuttle.steering.steer``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from masp.envs.shuttle.dynamics import target_cell
from masp.envs.shuttle.env import ShuttleParallelEnv


class Policy(Protocol):
    name: str

    def reset(self, env: ShuttleParallelEnv, seed: int | None = None) -> None: ...

    def act(self, observations: dict, infos: dict) -> dict[str, int]: ...


class RandomPolicy:
    """Uniform random actions (seeded)."""

    name = "random"

    def reset(self, env: ShuttleParallelEnv, seed: int | None = None) -> None:
        self.env = env
        self.rng = np.random.default_rng(seed)

    def act(self, observations: dict, infos: dict) -> dict[str, int]:
        n = self.env.config.n_actions
        return {agent: int(self.rng.integers(n)) for agent in self.env.agents}


class GuidedPolicy:
    """Follow the env's guidance: the first of forward, left, right that moves; else start a U-turn.

    This is the "guided" policy of the published env's reference traces (spec §11).
    """

    name = "guided"

    def reset(self, env: ShuttleParallelEnv, seed: int | None = None) -> None:
        if env.config.guidance == "off":
            raise ValueError("the guided policy follows the env's guidance, which this env switches off "
                             "(guidance='off'); give it an env with guidance='paper'")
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
