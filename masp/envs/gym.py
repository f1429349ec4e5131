"""Single-agent Gymnasium view of a one-shuttle env, for Stable-Baselines3 and imitation."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from .shuttle.env import ShuttleParallelEnv


class ShuttleGymEnv(gymnasium.Env):
    """The same dynamics as ``shuttle_v0.parallel_env(n_shuttles=1, ...)``, as a ``gymnasium.Env``.

    The info of ``reset`` and of every step carries ``action_mask`` (int8, see ``observation.action_mask``),
    the Gymnasium convention for masks; ``action_masks()``, which sb3-contrib's MaskablePPO calls, returns
    the same array. The last step's info also carries ``episode`` (see ``metrics.episode_report``).
    ``np_random`` and ``np_random_seed`` are the parallel env's: the generator the demand is drawn from.
    """

    metadata = {
        "render_modes": ShuttleParallelEnv.metadata["render_modes"],
        "render_fps": ShuttleParallelEnv.metadata["render_fps"],
    }

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        self.parallel = ShuttleParallelEnv(render_mode=render_mode, **kwargs)
        if self.parallel.config.n_shuttles != 1:
            raise ValueError(f"ShuttleGymEnv drives one shuttle; got n_shuttles={self.parallel.config.n_shuttles}")
        self.render_mode = render_mode
        self.agent = self.parallel.possible_agents[0]
        self.observation_space = self.parallel.observation_space(self.agent)
        self.action_space = self.parallel.action_space(self.agent)

    # The env's one generator is the parallel env's (Gymnasium's would draw nothing), so Env.reset's seeding
    # is not called; check_env reads the private attribute.
    @property
    def np_random(self) -> np.random.Generator:
        return self.parallel.np_random

    @np_random.setter
    def np_random(self, generator: np.random.Generator) -> None:
        self.parallel.np_random = generator

    @property
    def np_random_seed(self) -> int:
        return self.parallel.np_random_seed

    @property
    def _np_random(self) -> np.random.Generator | None:
        return self.parallel._np_random

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, infos = self.parallel.reset(seed=seed, options=options)
        return obs[self.agent], self._with_mask(infos[self.agent])

    def step(self, action):
        obs, rewards, terms, truncs, infos = self.parallel.step({self.agent: action})
        a = self.agent
        return obs[a], rewards[a], terms[a], truncs[a], self._with_mask(infos[a])

    def _with_mask(self, info: dict) -> dict:
        return {**info, "action_mask": self.action_masks()}

    def action_masks(self):
        return self.parallel.action_masks()[self.agent]

    def render(self):
        return self.parallel.render()

    def close(self) -> None:
        self.parallel.close()
