"""A saved SB3 policy behind the policy contract, for the single-shuttle view (the GAIL -> PPO models and
any other SB3 ``PPO`` on the same spaces). Needs the ``learn`` extra only: nothing here imports imitation.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
from stable_baselines3 import PPO

from masp.algos.cloning.recording import observation_array, observation_space_part
from masp.core.checkpoints import load_ppo


def check_model_spaces(
    model: PPO, observation_space: gymnasium.Space, action_space: gymnasium.Space, source: str
) -> None:
    """Raise ValueError unless ``model`` observes and acts like an env with these spaces (for a dict
    observation, its ``"observation"`` array)."""
    observation_space = observation_space_part(observation_space)
    size, n_actions = int(np.prod(observation_space.shape)), int(getattr(action_space, "n", -1))
    model_size = int(np.prod(model.observation_space.shape))
    model_actions = int(getattr(model.action_space, "n", -1))
    if (model_size, model_actions) != (size, n_actions):
        raise ValueError(
            f"{source} was trained for observations of size {model_size} and {model_actions} "
            f"actions, but this env has observations of size {size} and {n_actions} actions"
        )


class LearnedPolicy:
    """A saved SB3 model behind the Policy protocol: ``reset(env, seed)``, ``act(observations, infos)``."""

    name = "gail_ppo"

    def __init__(self, model: PPO, deterministic: bool = True, source: str = "model") -> None:
        self.model, self.deterministic, self.source = model, deterministic, source

    @classmethod
    def load(cls, path: str | Path, deterministic: bool = True) -> LearnedPolicy:
        return cls(load_ppo(path), deterministic, str(path))

    def reset(self, env, seed: int | None = None) -> None:
        """``env``: a one-shuttle ShuttleParallelEnv (or a ShuttleGymEnv); its spaces must match the model's."""
        n_agents = len(env.possible_agents) if hasattr(env, "possible_agents") else 1
        if n_agents != 1:  # the model sees one shuttle's observation: it would drive each shuttle as if alone
            raise ValueError(
                f"{self.source} is a one-shuttle SB3 model, but this env has {n_agents} shuttles; "
                "ippo:PATH applies one SB3 policy to every shuttle"
            )
        agent = env.possible_agents[0] if hasattr(env, "possible_agents") else None
        obs_space = env.observation_space(agent) if agent is not None else env.observation_space
        act_space = env.action_space(agent) if agent is not None else env.action_space
        check_model_spaces(self.model, obs_space, act_space, self.source)
        if seed is not None:
            self.model.set_random_seed(seed)  # only matters for stochastic actions

    def act(self, observations: dict, infos: dict) -> dict[str, int]:
        agents = list(observations)
        batch = np.stack([observation_array(observations[a]) for a in agents])
        actions, _ = self.model.predict(batch, deterministic=self.deterministic)
        return {a: int(x) for a, x in zip(agents, actions)}
