"""The one policy contract and the one episode loop, for any PettingZoo ParallelEnv.

Every method that acts in an env (planners, SB3 policies, MAPPO actors, random, the keyboard) is a
``Policy``: it is reset with the env it will drive and the episode's seed, then maps each step's
observations (and infos) to one action per live agent::

    policy.reset(env, seed)
    actions = policy.act(observations, infos)

``play_episode`` is the loop every caller uses (evaluator, demonstration recorder, DAgger, renderer,
MAPPO evaluation); what a caller does with each step goes in ``on_step``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


class Policy(Protocol):
    def reset(self, env: Any, seed: int | None = None) -> None: ...

    def act(self, observations: dict, infos: dict) -> dict[str, Any]: ...


@dataclass(frozen=True)
class Step:
    """One step as ``on_step`` sees it: what the agents saw, what they did, and what came of it."""

    t: int  # 0 for the first step after reset
    observations: dict
    infos: dict
    actions: dict
    rewards: dict
    terminations: dict
    truncations: dict
    next_observations: dict
    next_infos: dict


@dataclass(frozen=True)
class EpisodeResult:
    steps: int
    finished: bool  # every agent terminated or truncated (False: ``max_steps`` stopped it)
    infos: dict  # the last step's infos (the reset's if no step was taken)

    @property
    def report(self) -> dict | None:
        """The env's end-of-episode report (``infos[agent]["episode"]``) of the first agent that has one."""
        return next((info["episode"] for info in self.infos.values() if "episode" in info), None)


def play_episode(
    env: Any,
    policy: Policy,
    seed: int | None = None,
    options: dict | None = None,
    on_step: Callable[[Step], None] | None = None,
    on_reset: Callable[[dict, dict], None] | None = None,
    max_steps: int | None = None,
) -> EpisodeResult:
    """Reset ``env`` (``seed``, ``options``) and ``policy``, then step until every agent is done or
    ``max_steps`` steps were taken."""
    if max_steps is not None and (not isinstance(max_steps, int) or max_steps < 0):
        raise ValueError(f"max_steps must be None or an integer >= 0, got {max_steps!r}")
    observations, infos = env.reset(seed=seed, options=options)
    policy.reset(env, seed)
    if on_reset is not None:
        on_reset(observations, infos)
    t = 0
    while env.agents and (max_steps is None or t < max_steps):
        actions = policy.act(observations, infos)
        next_observations, rewards, terminations, truncations, next_infos = env.step(actions)
        if on_step is not None:
            on_step(
                Step(t, observations, infos, actions, rewards, terminations, truncations, next_observations, next_infos)
            )
        observations, infos = next_observations, next_infos
        t += 1
    return EpisodeResult(t, not env.agents, infos)


class RandomPolicy:
    """Uniform random actions, seeded by ``reset``; only among the allowed ones where the observation
    carries an ``action_mask``."""

    def reset(self, env: Any, seed: int | None = None) -> None:
        self.env = env
        self.rng = np.random.default_rng(seed)

    def act(self, observations: dict, infos: dict) -> dict[str, int]:
        actions = {}
        for agent in self.env.agents:
            space = self.env.action_space(agent)
            observation = observations.get(agent)
            if isinstance(observation, dict) and "action_mask" in observation:
                allowed = np.flatnonzero(observation["action_mask"])
                actions[agent] = int(space.start + self.rng.choice(allowed))
            else:
                actions[agent] = int(space.start + self.rng.integers(space.n))
        return actions
