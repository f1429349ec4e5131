"""Trained and random policies for a ParallelEnv, loaded from a checkpoint or handed over by the
trainer, and ``evaluate_policy``: the mean episode return of a policy."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..checkpoints import one_line
from .checkpoint import checkpoint_spec, read_checkpoint
from .config import MAPPOConfig
from .networks import Actor
from .vec_env import EnvFn, EnvSpec, read_observations


class MAPPOPolicy:
    """Drives a ParallelEnv with a trained shared actor: ``reset(seed)``, then ``act(obs, infos)``."""

    def __init__(self, actor: Actor, spec: EnvSpec, agent_id: bool, deterministic: bool = False):
        self.actor = actor.eval()
        self.spec = spec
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
        actor = Actor(in_dim, spec.n_actions, config.hidden_sizes, config.activation)
        try:
            actor.load_state_dict(checkpoint["actor"])
        except (RuntimeError, TypeError, AttributeError) as err:
            raise ValueError(f"checkpoint {path} is damaged ({one_line(err)})") from None
        return cls(actor, spec, config.actor_agent_id, deterministic)

    def reset(self, seed: int | None = None) -> None:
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


class RandomPolicy:
    """Uniform over the allowed actions: the baseline a trained policy has to beat."""

    def __init__(self, spec: EnvSpec):
        self.spec = spec
        self.rng = np.random.default_rng(0)
        self.t = 0

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        self.t = 0

    def act(self, observations: dict, infos: dict | None = None) -> dict[str, int]:
        _, mask = read_observations(self.spec, observations, f"policy step {self.t}")
        self.t += 1
        return {agent: int(self.rng.choice(np.flatnonzero(m))) for agent, m in zip(self.spec.agents, mask)}


def evaluate_policy(env_fn: EnvFn, policy: Any, n_episodes: int = 10, seed: int = 0) -> float:
    """Mean episode return (summed over steps, averaged over agents) of ``policy`` over k episodes.

    Episode k resets the env and the policy with ``seed + k``, so two policies evaluated with the same
    seed face the same initial states.
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    env = env_fn()
    returns = []
    try:
        for episode in range(n_episodes):
            observations, infos = env.reset(seed=seed + episode)
            policy.reset(seed + episode)
            total = defaultdict(float)
            while env.agents:
                observations, rewards, terms, truncs, infos = env.step(policy.act(observations, infos))
                for agent, reward in rewards.items():
                    total[agent] += float(reward)
                if any(terms.values()) or any(truncs.values()):
                    break
            returns.append(float(np.mean([total[a] for a in env.possible_agents])))
    finally:
        env.close()
    return float(np.mean(returns))
