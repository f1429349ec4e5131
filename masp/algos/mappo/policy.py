"""A trained MAPPO actor as a ``masp.core.episode.Policy``, loaded from a checkpoint or handed over by
the trainer, and ``evaluate_policy``: the mean episode return of any such policy."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from masp.core.checkpoints import check_network_size, one_line
from masp.core.episode import Policy, Step, play_episode

from .checkpoint import checkpoint_spec, read_checkpoint
from .config import MAPPOConfig
from .networks import Actor
from .vec_env import EnvFn, EnvSpec, inspect_env, read_observations


def check_env_fits(trained: EnvSpec, env: EnvSpec, source: str) -> None:
    """Raise ValueError unless an env's agents observe and act as those an actor was trained on."""

    def interface(spec: EnvSpec) -> str:
        agents = f"{spec.n_agents} agent{'s' if spec.n_agents != 1 else ''}"
        masks = "with" if spec.has_action_mask else "without"
        return f"{agents}, observations of size {spec.obs_dim}, {spec.n_actions} actions {masks} action masks"

    if interface(trained) != interface(env):
        raise ValueError(f"{source} was trained for {interface(trained)}, but this env has {interface(env)}")


class MAPPOPolicy:
    """Drives a ParallelEnv with a trained shared actor: ``reset(env, seed)``, then ``act(obs, infos)``."""

    def __init__(
        self, actor: Actor, spec: EnvSpec, agent_id: bool, deterministic: bool = False, source: str = "the actor"
    ):
        self.actor = actor.eval()
        self.spec = spec
        self.source = source
        self.agent_id = agent_id
        self.deterministic = deterministic
        self.rng = torch.Generator().manual_seed(0)
        self.t = 0

    @classmethod
    def from_checkpoint(cls, path: str | Path, deterministic: bool = False) -> MAPPOPolicy:
        checkpoint = read_checkpoint(path)
        try:
            config = MAPPOConfig(**checkpoint["config"])
        except (TypeError, ValueError) as err:
            raise ValueError(f"checkpoint {path} is damaged ({one_line(err)})") from None
        spec = checkpoint_spec(checkpoint, path)
        in_dim = spec.obs_dim + (spec.n_agents if config.actor_agent_id else 0)
        check_network_size(f"checkpoint {path}", {"actor": [in_dim, *config.hidden_sizes, spec.n_actions]})
        actor = Actor(in_dim, spec.n_actions, config.hidden_sizes, config.activation)
        try:
            actor.load_state_dict(checkpoint["actor"])
        except (RuntimeError, TypeError, AttributeError) as err:
            raise ValueError(f"checkpoint {path} is damaged ({one_line(err)})") from None
        return cls(actor, spec, config.actor_agent_id, deterministic, str(path))

    def reset(self, env: Any, seed: int | None = None) -> None:
        """``env``: a ParallelEnv whose agents observe and act as the actor was trained to."""
        check_env_fits(self.spec, inspect_env(env), self.source)
        # The actor needs nothing else of the env: only the sampling is seeded.
        self.rng.manual_seed(0 if seed is None else seed)
        self.t = 0

    @torch.no_grad()
    def act(self, observations: dict, infos: dict | None = None) -> dict[str, int]:
        obs, mask = read_observations(self.spec, observations, f"policy step {self.t}")
        self.t += 1
        x = torch.as_tensor(obs)
        if self.agent_id:
            x = torch.cat([x, torch.eye(self.spec.n_agents)], dim=-1)
        logits = self.actor(x, torch.as_tensor(mask))
        if self.deterministic:
            actions = logits.argmax(-1)
        else:
            actions = torch.multinomial(torch.softmax(logits, -1), 1, generator=self.rng).squeeze(-1)
        return {agent: int(a) for agent, a in zip(self.spec.agents, actions.tolist())}


def evaluate_policy(env_fn: EnvFn, policy: Policy, n_episodes: int = 10, seed: int = 0) -> float:
    """Mean episode return (summed over steps, averaged over agents) of ``policy`` over k episodes.

    Episode k resets the env and the policy with ``seed + k``, so two policies evaluated with the same
    seed face the same initial states.
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    env = env_fn()
    try:
        returns = [_episode_return(env, policy, seed + episode) for episode in range(n_episodes)]
    finally:
        env.close()
    return float(np.mean(returns))


def _episode_return(env: Any, policy: Policy, seed: int) -> float:
    totals = defaultdict(float)

    def add_rewards(step: Step) -> None:
        for agent, reward in step.rewards.items():
            totals[agent] += float(reward)

    play_episode(env, policy, seed, on_step=add_rewards)
    return float(np.mean([totals[agent] for agent in env.possible_agents]))
