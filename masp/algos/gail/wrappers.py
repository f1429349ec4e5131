"""The single-shuttle env copies a GAIL or PPO stage steps: the observation without its mask, the clock of
the time spent inside the envs, and the vector env of ``n_envs`` seeded copies (absorbing after the end
with ``gail.fixed_horizon``).
"""

from __future__ import annotations

import time

import gymnasium
import numpy as np
from seals.util import AbsorbAfterDoneWrapper
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from masp.algos.cloning.recording import observation_part, observation_space_part
from masp.algos.gail.config import TrainConfig
from masp.envs.gym import ShuttleGymEnv


class ObservationOnly(gymnasium.ObservationWrapper):
    """With ``action_masks=True`` the env observes a dict; the MLP policy takes its ``"observation"``."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.observation_space = observation_space_part(env.observation_space)

    def observation(self, observation: dict) -> np.ndarray:
        return observation_part(observation)


class EnvClock(gymnasium.Wrapper):
    """Adds the wall time spent inside the env (reset and step) to ``clock[0]``, for the profile."""

    def __init__(self, env: gymnasium.Env, clock: list[float]) -> None:
        super().__init__(env)
        self.clock = clock

    def reset(self, **kwargs):
        start = time.perf_counter()
        out = self.env.reset(**kwargs)
        self.clock[0] += time.perf_counter() - start
        return out

    def step(self, action):
        start = time.perf_counter()
        out = self.env.step(action)
        self.clock[0] += time.perf_counter() - start
        return out


def make_venv(config: TrainConfig, clock: list[float], for_gail: bool) -> VecEnv:
    """``n_envs`` copies in one process: the env runs ~25k steps/s, so subprocesses would only add IPC."""

    def make() -> gymnasium.Env:
        env: gymnasium.Env = EnvClock(ShuttleGymEnv(**config.env), clock)
        if isinstance(env.observation_space, gymnasium.spaces.Dict):
            env = ObservationOnly(env)
        if for_gail and config.gail.fixed_horizon:
            env = gymnasium.wrappers.TimeLimit(AbsorbAfterDoneWrapper(env), config.horizon())
        return env

    return DummyVecEnv([make] * config.n_envs)
