"""MAPPO: multi-agent PPO with a shared actor and a centralized critic, for PettingZoo ParallelEnvs.

Follows Yu et al. 2022, "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games":
one actor shared by all agents (parameter sharing) acting on each agent's own observation, one critic
that sees the global state, GAE, clipped policy and value losses, value normalisation, advantage
normalisation, orthogonal initialisation, gradient clipping, and the paper's defaults (15 epochs, one
mini-batch, lr 5e-4, hidden 64).

The environment contract (what the trainer checks and relies on):
  * a zero-argument factory ``env_fn()`` returns a PettingZoo ``ParallelEnv``;
  * agents are ``possible_agents`` for the whole episode, and all end together (terminations or
    truncations, never a mix);
  * every agent has the same Discrete action space and a Box observation of the same size, or a dict
    ``{"observation": Box, "action_mask": MultiBinary | Box of 0/1}`` when action masks are on;
  * ``env.state()`` / ``env.state_space`` give the global state for the critic;
  * ``infos[agent]["episode"]["metrics"]`` may carry numeric episode metrics; they are logged.

Reading order: config -> environment inspection -> vectorised env copies -> networks and value
normaliser -> GAE -> the trainer (rollout, update, checkpoints) -> policy wrappers and evaluation.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
import math
import multiprocessing as mp
import time
import traceback
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import cloudpickle
import numpy as np
import torch
from gymnasium import spaces
from torch import nn
from torch.nn import functional as F
from tqdm.auto import tqdm

from .checkpoints import CONVERT_HINT, PickledObjectsError, existing_file, load_tensors, one_line

EnvFn = Callable[[], Any]

# A logit this low gives an action probability of exactly 0 in float32 while staying finite, so the
# entropy term p * log p is 0 * (finite) = 0 instead of NaN.
MASKED_LOGIT = -1e9


# --------------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------------


@dataclass
class MAPPOConfig:
    """Every knob of the trainer. Defaults are the paper's unless a comment says otherwise."""

    # Budget: environment steps summed over env copies (one step of one copy moves all its agents).
    total_timesteps: int = 1_000_000
    n_envs: int = 8
    n_steps: int = 128  # rollout length per env copy between two updates
    vectorization: str = "sync"  # "sync": copies stepped in this process; "subproc": worker processes
    n_workers: int | None = None  # subproc only; None -> min(n_envs, cpu count)
    start_method: str = "forkserver"  # multiprocessing start method for subproc workers

    gamma: float = 0.99
    gae_lambda: float = 0.95

    n_epochs: int = 15
    n_minibatches: int = 1
    clip_coef: float = 0.2
    clip_value_loss: bool = True
    value_clip_coef: float = 0.2
    huber_delta: float | None = 10.0  # value loss: Huber with this delta (paper), None -> squared error
    ent_coef: float = 0.01
    # Weight of a behaviour-cloning loss (cross-entropy on the data ``clone`` fitted) added to every
    # actor update: keeps a cloned actor near its expert while PPO improves on it. 0: plain MAPPO.
    bc_coef: float = 0.0
    max_grad_norm: float = 10.0
    normalize_advantages: bool = True
    value_normalization: bool = True

    actor_lr: float = 5e-4
    critic_lr: float = 5e-4
    # Updates at the start that train the critic only: after ``clone`` the critic knows nothing, and
    # PPO on its advantages would first undo much of the cloned behaviour.
    critic_warmup_updates: int = 0
    adam_eps: float = 1e-5
    anneal_lr: bool = False  # linear decay to 0 over config.total_timesteps

    hidden_sizes: tuple[int, ...] = (64, 64)
    activation: str = "relu"  # "relu" or "tanh"
    critic_input: str = "state"  # "state": env.state(); "agent_specific": state + agent one-hot + own obs
    actor_agent_id: bool = False  # append the agent's one-hot id to the actor input

    seed: int = 0
    device: str = "cpu"
    # torch intra-op threads for this process (a process-wide setting). The networks are tiny, so
    # threading only adds synchronisation: one thread is several times faster on a busy CPU, and it
    # leaves the cores to env workers. None leaves torch's setting alone.
    torch_threads: int | None = 1
    log_dir: str | None = None  # TensorBoard run directory; None -> no logging
    checkpoint_dir: str | None = None  # None -> no periodic checkpoints
    checkpoint_every: int = 0  # updates between checkpoints; 0 -> only at the end of train()
    progress_bar: bool = True

    def __post_init__(self) -> None:
        # YAML and JSON give lists; a tuple keeps the config hashable and comparable.
        if isinstance(self.hidden_sizes, list):
            self.hidden_sizes = tuple(self.hidden_sizes)
        _require("critic_warmup_updates", _is_int(self.critic_warmup_updates) and self.critic_warmup_updates >= 0,
                 "an integer >= 0")
        for name in ("total_timesteps", "n_envs", "n_steps", "n_epochs", "n_minibatches"):
            _require(name, _is_int(getattr(self, name)) and getattr(self, name) >= 1, "an integer >= 1")
        _require("checkpoint_every", _is_int(self.checkpoint_every) and self.checkpoint_every >= 0,
                 "an integer >= 0")
        _require("seed", _is_int(self.seed), "an integer")
        for name in ("n_workers", "torch_threads"):
            value = getattr(self, name)
            _require(name, value is None or (_is_int(value) and value >= 1), "None or an integer >= 1")
        _require("vectorization", self.vectorization in ("sync", "subproc"), "'sync' or 'subproc'")
        _require("start_method", self.start_method in mp.get_all_start_methods(),
                 f"one of {mp.get_all_start_methods()}")
        _require("activation", self.activation in ("relu", "tanh"), "'relu' or 'tanh'")
        _require("critic_input", self.critic_input in ("state", "agent_specific"),
                 "'state' or 'agent_specific'")
        for name in ("gamma", "gae_lambda"):
            _require(name, _is_real(getattr(self, name)) and 0.0 <= getattr(self, name) <= 1.0, "in [0, 1]")
        for name in ("clip_coef", "value_clip_coef", "actor_lr", "critic_lr", "adam_eps", "max_grad_norm"):
            _require(name, _is_real(getattr(self, name)) and getattr(self, name) > 0.0, "a number > 0")
        _require("ent_coef", _is_real(self.ent_coef) and self.ent_coef >= 0.0, "a number >= 0")
        _require("bc_coef", _is_real(self.bc_coef) and self.bc_coef >= 0.0, "a number >= 0")
        _require("huber_delta", self.huber_delta is None or (_is_real(self.huber_delta) and self.huber_delta > 0),
                 "None or a number > 0")
        _require("hidden_sizes", isinstance(self.hidden_sizes, tuple) and len(self.hidden_sizes) >= 1
                 and all(_is_int(h) and h >= 1 for h in self.hidden_sizes), "a non-empty list of integers >= 1")
        for name in ("clip_value_loss", "normalize_advantages", "value_normalization", "anneal_lr",
                     "actor_agent_id", "progress_bar"):
            _require(name, isinstance(getattr(self, name), bool), "a bool")
        try:
            torch.device(self.device)
        except (RuntimeError, TypeError) as err:
            raise ValueError(f"MAPPOConfig.device: {self.device!r} is not a torch device ({err})") from None


def _is_int(x: Any) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def _is_real(x: Any) -> bool:
    return isinstance(x, (int, float, np.number)) and not isinstance(x, bool) and math.isfinite(x)


def _require(name: str, ok: bool, what: str) -> None:
    if not ok:
        raise ValueError(f"MAPPOConfig.{name} must be {what}")


# Fields that change how a run is executed or how long it lasts, not what it computes: a checkpoint may
# be resumed under different values of these.
_RUNTIME_FIELDS = frozenset({"total_timesteps", "vectorization", "n_workers", "start_method", "device",
                             "torch_threads", "log_dir", "checkpoint_dir", "checkpoint_every", "progress_bar"})


# --------------------------------------------------------------------------------------------------
# Environment inspection and observation reading
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EnvSpec:
    """What the trainer needs to know about an environment, read once from its spaces."""

    agents: tuple[str, ...]
    obs_dim: int
    n_actions: int
    state_dim: int
    has_action_mask: bool

    @property
    def n_agents(self) -> int:
        return len(self.agents)


def inspect_env(env: Any) -> EnvSpec:
    """Check that ``env`` fits MAPPO's contract and read its sizes. Raises ValueError otherwise."""
    agents = tuple(env.possible_agents)
    if not agents:
        raise ValueError("environment has zero agents (possible_agents is empty)")

    action_spaces = {a: env.action_space(a) for a in agents}
    for agent, space in action_spaces.items():
        if not isinstance(space, spaces.Discrete):
            # ValueError, not TypeError, for every unsupported env: callers handle one exception type.
            raise ValueError(f"MAPPO needs Discrete action spaces; agent {agent!r} has {space}")
    if len({space.n for space in action_spaces.values()}) > 1:
        detail = ", ".join(f"{a}: {s}" for a, s in action_spaces.items())
        raise ValueError(f"heterogeneous action spaces: the shared actor needs one action set ({detail})")
    n_actions = int(action_spaces[agents[0]].n)

    obs_dims, masked = {}, {}
    for agent in agents:
        space = env.observation_space(agent)
        masked[agent] = isinstance(space, spaces.Dict)
        if masked[agent]:
            if set(space.spaces) != {"observation", "action_mask"}:
                raise ValueError(f"agent {agent!r}: dict observations must have exactly the keys "
                                 f"'observation' and 'action_mask', got {sorted(space.spaces)}")
            mask_space = space["action_mask"]
            if not isinstance(mask_space, (spaces.MultiBinary, spaces.Box)) or \
                    int(np.prod(mask_space.shape)) != n_actions:
                raise ValueError(f"agent {agent!r}: action_mask space {mask_space} must be MultiBinary or "
                                 f"Box with {n_actions} entries, one per action")
            space = space["observation"]
        if not isinstance(space, spaces.Box):
            raise ValueError(f"agent {agent!r}: observation space must be a Box, got {space}")
        obs_dims[agent] = int(np.prod(space.shape))
    if len(set(obs_dims.values())) > 1:
        raise ValueError(f"observation size mismatch between agents: the shared actor needs one size ({obs_dims})")
    if len(set(masked.values())) > 1:
        raise ValueError(f"either all agents or none must have action masks ({masked})")

    if not hasattr(env, "state_space") or not callable(getattr(env, "state", None)):
        raise ValueError("the centralized critic needs env.state() and env.state_space")
    return EnvSpec(agents=agents, obs_dim=obs_dims[agents[0]], n_actions=n_actions,
                   state_dim=int(np.prod(env.state_space.shape)), has_action_mask=masked[agents[0]])


def read_observations(spec: EnvSpec, observations: dict, where: str) -> tuple[np.ndarray, np.ndarray]:
    """One env's observation dict -> (obs [n_agents, obs_dim] float32, mask [n_agents, n_actions] bool).

    Without action masks every action is allowed, so downstream code has one path. ``where`` names the
    env copy and step in error messages.
    """
    obs = np.empty((spec.n_agents, spec.obs_dim), dtype=np.float32)
    mask = np.ones((spec.n_agents, spec.n_actions), dtype=bool)
    for k, agent in enumerate(spec.agents):
        if agent not in observations:
            raise ValueError(f"{where}: no observation for agent {agent!r}; MAPPO needs every agent in "
                             f"possible_agents present for the whole episode")
        value = observations[agent]
        if spec.has_action_mask:
            agent_mask = np.asarray(value["action_mask"]).reshape(-1)
            if agent_mask.size != spec.n_actions:
                raise ValueError(f"{where}: action mask of agent {agent!r} has {agent_mask.size} entries, "
                                 f"expected {spec.n_actions}")
            mask[k] = agent_mask != 0
            if not mask[k].any():
                raise ValueError(f"{where}: action mask of agent {agent!r} forbids every action")
            value = value["observation"]
        flat = np.asarray(value, dtype=np.float32).reshape(-1)
        if flat.size != spec.obs_dim:
            raise ValueError(f"{where}: observation of agent {agent!r} has {flat.size} values, "
                             f"expected {spec.obs_dim}")
        obs[k] = flat
    return obs, mask


def _read_state(spec: EnvSpec, env: Any, where: str) -> np.ndarray:
    state = np.asarray(env.state(), dtype=np.float32).reshape(-1)
    if state.size != spec.state_dim:
        raise ValueError(f"{where}: env.state() has {state.size} values, state_space says {spec.state_dim}")
    return state


def _all_or_none(flags: dict, agents: Sequence[str], what: str, where: str) -> bool:
    values = [bool(flags.get(a, False)) for a in agents]
    if any(values) and not all(values):
        raise ValueError(f"{where}: only some agents have {what} ({dict(zip(agents, values))}); "
                         f"MAPPO needs all agents to end their episode together")
    return values[0]


# --------------------------------------------------------------------------------------------------
# Vectorised environment copies
# --------------------------------------------------------------------------------------------------


@dataclass
class VecStep:
    """The result of stepping every env copy once. Leading axis: env copy."""

    obs: np.ndarray  # [E, A, obs_dim]; the first observation of the next episode where one ended
    masks: np.ndarray  # [E, A, n_actions] bool, matching obs
    states: np.ndarray  # [E, state_dim], matching obs
    rewards: np.ndarray  # [E, A]
    terminated: np.ndarray  # [E] bool
    truncated: np.ndarray  # [E] bool
    final_obs: np.ndarray  # [E, A, obs_dim]; last observation of the episode that ended (else = obs)
    final_states: np.ndarray  # [E, state_dim]; likewise
    episodes: list[dict]  # finished episodes: {"env", "return", "length", "metrics"}

    @staticmethod
    def concat(parts: Sequence[VecStep]) -> VecStep:
        arrays = {f.name: np.concatenate([getattr(p, f.name) for p in parts])
                  for f in dataclasses.fields(VecStep) if f.name != "episodes"}
        return VecStep(**arrays, episodes=[ep for p in parts for ep in p.episodes])


class SyncParallelVecEnv:
    """A batch of ParallelEnv copies stepped one after another in this process, with auto-reset.

    ``first_index`` is the global index of the first copy, so that a slice run inside a subprocess
    worker names the right copy in errors and episode records.
    """

    def __init__(self, env_fn: EnvFn, n_envs: int, spec: EnvSpec, first_index: int = 0):
        self.envs = [env_fn() for _ in range(n_envs)]
        self.spec = spec
        self.first_index = first_index
        self.ep_returns = np.zeros((n_envs, spec.n_agents), dtype=np.float64)
        self.ep_lengths = np.zeros(n_envs, dtype=np.int64)

    def _where(self, i: int) -> str:
        return f"env copy {self.first_index + i}, episode step {self.ep_lengths[i]}"

    def _reset_one(self, i: int, seed: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        observations, _ = self.envs[i].reset(seed=seed)
        self.ep_returns[i] = 0.0
        self.ep_lengths[i] = 0
        if not self.envs[i].agents:
            raise ValueError(f"{self._where(i)}: reset() returned zero agents")
        obs, mask = read_observations(self.spec, observations, self._where(i))
        return obs, mask, _read_state(self.spec, self.envs[i], self._where(i))

    def reset(self, seeds: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        obs, masks, states = zip(*(self._reset_one(i, int(s)) for i, s in enumerate(seeds)))
        return np.stack(obs), np.stack(masks), np.stack(states)

    def step(self, actions: np.ndarray) -> VecStep:
        agents = self.spec.agents
        out = {name: [] for name in ("obs", "masks", "states", "rewards", "terminated", "truncated",
                                     "final_obs", "final_states")}
        episodes = []
        for i, env in enumerate(self.envs):
            observations, rewards, terms, truncs, infos = env.step(
                {a: int(actions[i, k]) for k, a in enumerate(agents)})
            self.ep_lengths[i] += 1
            where = self._where(i)
            reward = np.array([float(rewards[a]) for a in agents], dtype=np.float32)
            self.ep_returns[i] += reward
            terminated = _all_or_none(terms, agents, "terminated", where)
            truncated = _all_or_none(truncs, agents, "been truncated", where)
            obs, mask = read_observations(self.spec, observations, where) if not (terminated or truncated) \
                else _read_final_observations(self.spec, observations, where)
            state = _read_state(self.spec, env, where)
            final_obs, final_state = obs, state
            if terminated or truncated:
                episodes.append({"env": self.first_index + i, "return": float(self.ep_returns[i].mean()),
                                 "length": int(self.ep_lengths[i]), "metrics": _episode_metrics(infos, agents)})
                obs, mask, state = self._reset_one(i, None)  # unseeded: the env's own RNG carries on
            for name, value in (("obs", obs), ("masks", mask), ("states", state), ("rewards", reward),
                                ("terminated", terminated), ("truncated", truncated),
                                ("final_obs", final_obs), ("final_states", final_state)):
                out[name].append(value)
        return VecStep(**{name: np.stack(values) for name, values in out.items()}, episodes=episodes)

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _read_final_observations(spec: EnvSpec, observations: dict, where: str) -> tuple[np.ndarray, np.ndarray]:
    # The last observation of an episode only feeds the critic (truncation bootstrap), never the actor,
    # so an all-zero action mask there is legitimate: ignore masks.
    unmasked = {a: (o["observation"] if spec.has_action_mask else o) for a, o in observations.items()}
    return read_observations(dataclasses.replace(spec, has_action_mask=False), unmasked, where)


def _episode_metrics(infos: dict, agents: Sequence[str]) -> dict[str, float]:
    """Numeric entries of infos[agent]["episode"]["metrics"], averaged over the agents that report them."""
    collected = defaultdict(list)
    for agent in agents:
        metrics = (infos.get(agent) or {}).get("episode", {}).get("metrics", {})
        for key, value in metrics.items():
            if isinstance(value, (int, float, np.number)):
                collected[key].append(float(value))
    return {key: float(np.mean(values)) for key, values in collected.items()}


def _subproc_worker(conn: Any, env_fn_blob: bytes, n_envs: int, first_index: int, spec: EnvSpec) -> None:
    torch.set_num_threads(1)  # the worker only steps envs; don't let torch fight the main process for cores
    vec = None
    try:
        vec = SyncParallelVecEnv(cloudpickle.loads(env_fn_blob), n_envs, spec, first_index)
        while True:
            command, args = conn.recv()
            if command == "close":
                break
            try:
                conn.send(("ok", getattr(vec, command)(*args)))
            except Exception as err:
                conn.send(("error", (err, traceback.format_exc())))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        if vec is not None:
            vec.close()
        conn.close()


class SubprocParallelVecEnv:
    """The env copies split into slices, each stepped by a SyncParallelVecEnv in its own process.

    It pays when one env step costs much more than the pipe round trip (~50-100 us), i.e. for heavy
    simulators; for light envs the sync version is faster. Results are identical to the sync version
    because every copy gets the same seed whichever worker runs it.
    """

    def __init__(self, env_fn: EnvFn, n_envs: int, spec: EnvSpec, n_workers: int, start_method: str):
        ctx = mp.get_context(start_method)
        if start_method == "forkserver":
            # The server imports torch and this module once; each worker is then a cheap fork of it
            # instead of a fresh interpreter importing torch (seconds per worker).
            ctx.set_forkserver_preload([__name__])
        self.slices = list(np.array_split(np.arange(n_envs), min(n_workers, n_envs)))
        blob = cloudpickle.dumps(env_fn)
        self.conns, self.processes = [], []
        for indices in self.slices:
            parent, child = ctx.Pipe()
            process = ctx.Process(target=_subproc_worker, args=(child, blob, len(indices), int(indices[0]), spec),
                                  daemon=True)
            process.start()
            child.close()
            self.conns.append(parent)
            self.processes.append(process)

    def _call(self, command: str, args_per_worker: Sequence[tuple]) -> list[Any]:
        for conn, args in zip(self.conns, args_per_worker):
            conn.send((command, args))
        replies = [conn.recv() for conn in self.conns]
        for status, value in replies:
            if status == "error":
                err, trace = value
                raise err from RuntimeError(f"in a subprocess env worker:\n{trace}")
        return [value for _, value in replies]

    def reset(self, seeds: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        parts = self._call("reset", [([int(seeds[i]) for i in s],) for s in self.slices])
        return tuple(np.concatenate(arrays) for arrays in zip(*parts))

    def step(self, actions: np.ndarray) -> VecStep:
        return VecStep.concat(self._call("step", [(actions[s],) for s in self.slices]))

    def close(self) -> None:
        for conn in self.conns:
            try:
                conn.send(("close", ()))
            except (BrokenPipeError, OSError):
                pass
        for process in self.processes:
            process.join(timeout=5)
            if process.is_alive():
                process.terminate()


# --------------------------------------------------------------------------------------------------
# Networks, value normaliser, GAE
# --------------------------------------------------------------------------------------------------


def _mlp(in_dim: int, hidden: Sequence[int], out_dim: int, activation: str, out_gain: float) -> nn.Sequential:
    """Orthogonally initialised MLP: gain sqrt(2) (ReLU) or 5/3 (tanh) on hidden layers, zero biases."""
    act_cls = nn.ReLU if activation == "relu" else nn.Tanh
    hidden_gain = nn.init.calculate_gain(activation)
    layers, width = [], in_dim
    for h in hidden:
        layers += [_orthogonal(nn.Linear(width, h), hidden_gain), act_cls()]
        width = h
    layers.append(_orthogonal(nn.Linear(width, out_dim), out_gain))
    return nn.Sequential(*layers)


def _orthogonal(layer: nn.Linear, gain: float) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, gain)
    nn.init.zeros_(layer.bias)
    return layer


class Actor(nn.Module):
    """Shared policy: per-agent input -> masked action logits. A small output gain (0.01) starts the
    policy near uniform, which the paper's code also does."""

    def __init__(self, in_dim: int, n_actions: int, hidden: Sequence[int], activation: str):
        super().__init__()
        self.net = _mlp(in_dim, hidden, n_actions, activation, out_gain=0.01)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return self.net(x).masked_fill(~mask, MASKED_LOGIT)


class Critic(nn.Module):
    """Centralized value function: critic input -> one (normalised) value per agent."""

    def __init__(self, in_dim: int, hidden: Sequence[int], activation: str):
        super().__init__()
        self.net = _mlp(in_dim, hidden, 1, activation, out_gain=1.0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)


class ValueNormalizer:
    """Running mean and variance of value targets (all returns seen so far, exact parallel update).

    The critic regresses normalised returns, so its output scale stays near 1 whatever the reward scale;
    ``denormalize`` turns its outputs back into returns for GAE and bootstrapping. Disabled, it is the
    identity.
    """

    def __init__(self, enabled: bool = True, eps: float = 1e-8):
        self.enabled = enabled
        self.eps = eps
        self.mean = 0.0
        self.var = 1.0
        self.count = 0

    def update(self, x: torch.Tensor) -> None:
        if not self.enabled:
            return
        x = x.detach().double().reshape(-1)
        n, batch_mean, batch_var = x.numel(), x.mean().item(), x.var(unbiased=False).item()
        total = self.count + n
        delta = batch_mean - self.mean
        # Chan et al.'s pairwise combination of (count, mean, M2); exact for any batch split.
        m2 = self.var * self.count + batch_var * n + delta * delta * self.count * n / total
        self.mean += delta * n / total
        self.var = m2 / total
        self.count = total

    @property
    def std(self) -> float:
        return math.sqrt(self.var + self.eps)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std if self.enabled else x

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.std + self.mean if self.enabled else x

    def state_dict(self) -> dict:
        return {"mean": self.mean, "var": self.var, "count": self.count}

    def load_state_dict(self, state: dict) -> None:
        self.mean, self.var, self.count = state["mean"], state["var"], state["count"]


def compute_gae(rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor, last_values: torch.Tensor,
                gamma: float, gae_lambda: float) -> torch.Tensor:
    """Generalised advantage estimates, time on axis 0.

    ``dones[t]`` says the episode ended with transition t (its reward already holds any truncation
    bootstrap), so neither the next value nor later advantages flow back across it. ``values`` and
    ``last_values`` are in return units (denormalised).
    """
    advantages = torch.zeros_like(rewards)
    next_advantage = torch.zeros_like(last_values)
    next_value = last_values
    for t in reversed(range(rewards.shape[0])):
        not_done = 1.0 - dones[t].to(rewards.dtype)
        delta = rewards[t] + gamma * next_value * not_done - values[t]
        next_advantage = delta + gamma * gae_lambda * not_done * next_advantage
        advantages[t] = next_advantage
        next_value = values[t]
    return advantages


# --------------------------------------------------------------------------------------------------
# The trainer
# --------------------------------------------------------------------------------------------------


class Rollout(NamedTuple):
    """One rollout, flattened to samples (n_steps * n_envs * n_agents) for the update."""

    actor_inputs: torch.Tensor
    masks: torch.Tensor
    critic_inputs: torch.Tensor
    actions: torch.Tensor
    log_probs: torch.Tensor
    values: torch.Tensor  # critic estimates in return units
    advantages: torch.Tensor
    returns: torch.Tensor  # advantages + values: the value targets
    rewards: torch.Tensor  # [n_steps, n_envs, n_agents], with truncation bootstraps folded in
    dones: torch.Tensor  # [n_steps, n_envs]
    episodes: list[dict]


class MAPPO:
    """MAPPO trainer. ``train()`` alternates ``collect_rollout()`` and ``learn()``."""

    def __init__(self, env_fn: EnvFn, config: MAPPOConfig | None = None):
        self.env_fn = env_fn
        self.config = cfg = config if config is not None else MAPPOConfig()
        probe = env_fn()
        try:
            self.spec = inspect_env(probe)
        finally:
            probe.close()
        batch = cfg.n_steps * cfg.n_envs * self.spec.n_agents
        if cfg.n_minibatches > batch:
            raise ValueError(f"MAPPOConfig.n_minibatches ({cfg.n_minibatches}) exceeds the samples per "
                             f"update (n_steps * n_envs * n_agents = {batch})")
        self.device = torch.device(cfg.device)
        if cfg.torch_threads is not None:
            torch.set_num_threads(cfg.torch_threads)

        torch.manual_seed(cfg.seed)  # network initialisation
        # A private generator drives action sampling and mini-batch shuffling, so results do not depend
        # on whatever else uses torch's global RNG, and its state can go into checkpoints.
        self.rng = torch.Generator(device=self.device).manual_seed(cfg.seed)
        actor_in = self.spec.obs_dim + (self.spec.n_agents if cfg.actor_agent_id else 0)
        self.critic_dim = self.spec.state_dim + (
            self.spec.n_agents + self.spec.obs_dim if cfg.critic_input == "agent_specific" else 0)
        self.actor = Actor(actor_in, self.spec.n_actions, cfg.hidden_sizes, cfg.activation).to(self.device)
        self.critic = Critic(self.critic_dim, cfg.hidden_sizes, cfg.activation).to(self.device)
        # Separate optimisers as in the paper: each net has its own lr and gradient-norm budget.
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr, eps=cfg.adam_eps)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr, eps=cfg.adam_eps)
        self.value_normalizer = ValueNormalizer(cfg.value_normalization)
        self.agent_ids = torch.eye(self.spec.n_agents, device=self.device)

        self.global_step = 0  # env steps, summed over copies
        self.n_updates = 0
        self.n_episodes = 0
        self.demonstrations: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None  # set by clone()
        self.history: list[dict] = []  # one record per update since update 1 (restored by load)
        self.vec_env: SyncParallelVecEnv | SubprocParallelVecEnv | None = None
        self._next: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # obs, masks, states

    # ---- inputs ---------------------------------------------------------------------------------

    def _actor_input(self, obs: torch.Tensor) -> torch.Tensor:
        """obs [..., A, obs_dim] -> actor input, with the agent one-hot appended if configured."""
        if not self.config.actor_agent_id:
            return obs
        return torch.cat([obs, self.agent_ids.expand(*obs.shape[:-1], -1)], dim=-1)

    def _critic_input(self, states: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """states [..., state_dim], obs [..., A, obs_dim] -> critic input [..., A, critic_dim]."""
        shared = states.unsqueeze(-2).expand(*obs.shape[:-1], -1)
        if self.config.critic_input == "state":
            return shared
        return torch.cat([shared, self.agent_ids.expand(*obs.shape[:-1], -1), obs], dim=-1)

    def _tensor(self, x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(x, device=self.device)

    # ---- environments ---------------------------------------------------------------------------

    def _make_vec_env(self) -> SyncParallelVecEnv | SubprocParallelVecEnv:
        cfg = self.config
        if cfg.vectorization == "subproc":
            n_workers = cfg.n_workers or min(cfg.n_envs, mp.cpu_count())
            return SubprocParallelVecEnv(self.env_fn, cfg.n_envs, self.spec, n_workers, cfg.start_method)
        return SyncParallelVecEnv(self.env_fn, cfg.n_envs, self.spec)

    def _ensure_envs(self) -> None:
        cfg = self.config
        if self.vec_env is None:
            self.vec_env = self._make_vec_env()
        if self._next is None:
            # Copy i starts from seed + i. Checkpoints hold no env state (it could only be restored by
            # unpickling), so after a resume, or close(), episodes restart at seeds derived from
            # (seed, update): reproducible, though not the episodes an uninterrupted run was in.
            seeds = [cfg.seed + i for i in range(cfg.n_envs)] if self.n_updates == 0 else \
                np.random.SeedSequence([cfg.seed, self.n_updates]).generate_state(cfg.n_envs).tolist()
            self._next = self.vec_env.reset(seeds)

    def close(self) -> None:
        if self.vec_env is not None:
            self.vec_env.close()
            self.vec_env = None
            self._next = None

    # ---- rollout --------------------------------------------------------------------------------

    @torch.no_grad()
    def collect_rollout(self) -> Rollout:
        """Step all env copies n_steps times with the current policy, then compute GAE."""
        cfg, spec = self.config, self.spec
        self._ensure_envs()
        steps, n_envs, n_agents = cfg.n_steps, cfg.n_envs, spec.n_agents
        obs_buf = torch.zeros(steps, n_envs, n_agents, spec.obs_dim, device=self.device)
        mask_buf = torch.zeros(steps, n_envs, n_agents, spec.n_actions, dtype=torch.bool, device=self.device)
        critic_buf = torch.zeros(steps, n_envs, n_agents, self.critic_dim, device=self.device)
        action_buf = torch.zeros(steps, n_envs, n_agents, dtype=torch.long, device=self.device)
        logp_buf = torch.zeros(steps, n_envs, n_agents, device=self.device)
        value_buf = torch.zeros(steps, n_envs, n_agents, device=self.device)
        reward_buf = torch.zeros(steps, n_envs, n_agents, device=self.device)
        done_buf = torch.zeros(steps, n_envs, dtype=torch.bool, device=self.device)
        episodes = []

        obs, masks, states = (self._tensor(x) for x in self._next)
        for t in range(steps):
            critic_in = self._critic_input(states, obs)
            logits = self.actor(self._actor_input(obs), masks)
            probs = torch.softmax(logits, dim=-1)
            actions = torch.multinomial(probs.reshape(-1, spec.n_actions), 1, generator=self.rng)
            actions = actions.reshape(n_envs, n_agents)
            obs_buf[t], mask_buf[t], critic_buf[t], action_buf[t] = obs, masks, critic_in, actions
            logp_buf[t] = torch.log_softmax(logits, dim=-1).gather(-1, actions.unsqueeze(-1)).squeeze(-1)
            value_buf[t] = self.critic(critic_in)

            result = self.vec_env.step(actions.cpu().numpy())
            rewards = self._tensor(result.rewards)
            # A time limit is not part of the task: the return goes on past it, so the critic's value of
            # the state the episode was cut at is folded into the last reward. A termination has no future.
            cut = result.truncated & ~result.terminated
            if cut.any():
                final_in = self._critic_input(self._tensor(result.final_states[cut]),
                                              self._tensor(result.final_obs[cut]))
                rewards[self._tensor(cut)] += cfg.gamma * self.value_normalizer.denormalize(self.critic(final_in))
            reward_buf[t] = rewards
            done_buf[t] = self._tensor(result.terminated | result.truncated)
            episodes.extend(result.episodes)
            self.global_step += n_envs
            obs, masks, states = self._tensor(result.obs), self._tensor(result.masks), self._tensor(result.states)
        self._next = (obs.cpu().numpy(), masks.cpu().numpy(), states.cpu().numpy())
        self.n_episodes += len(episodes)

        # GAE runs in return units, so the normalised critic outputs are mapped back first.
        values = self.value_normalizer.denormalize(value_buf)
        last_values = self.value_normalizer.denormalize(self.critic(self._critic_input(states, obs)))
        advantages = compute_gae(reward_buf, values, done_buf.unsqueeze(-1), last_values, cfg.gamma, cfg.gae_lambda)

        def flat(x: torch.Tensor) -> torch.Tensor:  # [steps, envs, agents, ...] -> [samples, ...]
            return x.reshape(steps * n_envs * n_agents, *x.shape[3:])

        return Rollout(flat(self._actor_input(obs_buf)), flat(mask_buf), flat(critic_buf), flat(action_buf),
                       flat(logp_buf), flat(values), flat(advantages), flat(advantages + values),
                       reward_buf, done_buf, episodes)

    # ---- update ---------------------------------------------------------------------------------

    def _value_loss(self, error: torch.Tensor) -> torch.Tensor:
        if self.config.huber_delta is None:
            return 0.5 * error.pow(2)
        return F.huber_loss(error, torch.zeros_like(error), reduction="none", delta=self.config.huber_delta)

    def learn(self, rollout: Rollout) -> dict[str, float]:
        """PPO epochs over one rollout. Returns the update's mean losses and diagnostics."""
        cfg = self.config
        # Targets are normalised with statistics that include this rollout's returns. The old value
        # predictions (for value clipping) are re-expressed under the same statistics so that the clip
        # compares like with like.
        self.value_normalizer.update(rollout.returns)
        targets = self.value_normalizer.normalize(rollout.returns)
        old_values = self.value_normalizer.normalize(rollout.values)
        advantages = rollout.advantages
        if cfg.normalize_advantages:  # over the whole batch, as in the paper's code
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)

        sums = defaultdict(float)
        n_batches = 0
        for _ in range(cfg.n_epochs):
            order = torch.randperm(len(advantages), generator=self.rng, device=self.device)
            for idx in torch.tensor_split(order, cfg.n_minibatches):
                logits = self.actor(rollout.actor_inputs[idx], rollout.masks[idx])
                log_probs_all = torch.log_softmax(logits, dim=-1)
                log_probs = log_probs_all.gather(-1, rollout.actions[idx].unsqueeze(-1)).squeeze(-1)
                entropy = -(log_probs_all.exp() * log_probs_all).sum(-1).mean()
                log_ratio = log_probs - rollout.log_probs[idx]
                ratio = log_ratio.exp()
                adv = advantages[idx]
                policy_loss = -torch.min(ratio * adv, ratio.clamp(1 - cfg.clip_coef, 1 + cfg.clip_coef) * adv).mean()
                actor_loss = policy_loss - cfg.ent_coef * entropy
                if cfg.bc_coef:
                    demo = torch.randint(len(self.demonstrations[2]), (len(idx),), generator=self.rng,
                                         device=self.device)
                    bc_loss = F.cross_entropy(self.actor(self.demonstrations[0][demo], self.demonstrations[1][demo]),
                                              self.demonstrations[2][demo])
                    actor_loss = actor_loss + cfg.bc_coef * bc_loss
                    sums["bc_loss"] += bc_loss.item()
                self.actor_optimizer.zero_grad()
                actor_loss.backward()
                actor_grad = nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.max_grad_norm)
                if self.n_updates >= cfg.critic_warmup_updates:
                    self.actor_optimizer.step()

                values = self.critic(rollout.critic_inputs[idx])
                value_loss = self._value_loss(values - targets[idx])
                if cfg.clip_value_loss:
                    clipped = old_values[idx] + (values - old_values[idx]).clamp(-cfg.value_clip_coef,
                                                                                 cfg.value_clip_coef)
                    value_loss = torch.max(value_loss, self._value_loss(clipped - targets[idx]))
                value_loss = value_loss.mean()
                self.critic_optimizer.zero_grad()
                value_loss.backward()
                critic_grad = nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.max_grad_norm)
                self.critic_optimizer.step()

                with torch.no_grad():
                    sums["policy_loss"] += policy_loss.item()
                    sums["value_loss"] += value_loss.item()
                    sums["entropy"] += entropy.item()
                    sums["approx_kl"] += ((ratio - 1) - log_ratio).mean().item()  # Schulman's k3 estimator
                    sums["clip_fraction"] += ((ratio - 1).abs() > cfg.clip_coef).float().mean().item()
                    sums["actor_grad_norm"] += actor_grad.item()
                    sums["critic_grad_norm"] += critic_grad.item()
                n_batches += 1
        stats = {key: value / n_batches for key, value in sums.items()}
        return_var = rollout.returns.var().item()
        stats["explained_variance"] = float("nan") if return_var == 0 else \
            1.0 - (rollout.returns - rollout.values).var().item() / return_var
        return stats

    def clone(self, observations: np.ndarray, masks: np.ndarray, actions: np.ndarray, epochs: int,
              batch_size: int, lr: float, anneal_lr: bool = False) -> float:
        """Behaviour cloning: fit the shared actor to an expert's actions by maximum likelihood.

        ``observations`` (steps, agents, obs_dim), ``masks`` (steps, agents, n_actions) and
        ``actions`` (steps, agents), one row per joint step. Returns the share of the expert's
        actions the actor's most likely action matches afterwards. The actor's PPO optimiser is
        untouched: cloning uses its own. ``anneal_lr``: the rate falls linearly to 0 over the epochs.
        """
        obs, mask, target = self._demonstration_tensors(observations, masks, actions)
        if not (len(obs) == len(mask) == len(target)):
            raise ValueError(f"clone: {len(obs)} observations, {len(mask)} masks and {len(target)} actions")
        if not bool(mask.gather(1, target[:, None]).all()):
            raise ValueError("clone: some expert actions are forbidden by their action mask")
        self.demonstrations = (obs, mask, target)  # for the bc_coef loss
        optimizer = torch.optim.Adam(self.actor.parameters(), lr=lr, eps=self.config.adam_eps)
        batches = math.ceil(len(target) / batch_size)
        for epoch in tqdm(range(epochs), desc="clone", unit="epoch", disable=not self.config.progress_bar,
                          leave=False):
            order = torch.randperm(len(target), generator=self.rng, device=self.device)
            for k, idx in enumerate(order.split(batch_size)):
                if anneal_lr:
                    optimizer.param_groups[0]["lr"] = lr * (1 - (epoch * batches + k) / (epochs * batches))
                loss = F.cross_entropy(self.actor(obs[idx], mask[idx]), target[idx])
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(self.actor.parameters(), self.config.max_grad_norm)
                optimizer.step()
        return self._agreement(obs, mask, target)

    def agreement(self, observations: np.ndarray, masks: np.ndarray, actions: np.ndarray) -> float:
        """The share of ``actions`` (shaped as for ``clone``) that the actor's most likely action matches."""
        return self._agreement(*self._demonstration_tensors(observations, masks, actions))

    def _demonstration_tensors(self, observations, masks, actions) -> tuple[torch.Tensor, ...]:
        """(steps, agents, ...) arrays as flat per-sample actor inputs, masks and targets."""
        return (self._actor_input(self._tensor(np.asarray(observations, np.float32))).flatten(0, 1),
                self._tensor(np.asarray(masks, bool)).flatten(0, 1),
                self._tensor(np.asarray(actions, np.int64)).flatten())

    @torch.no_grad()
    def _agreement(self, obs: torch.Tensor, mask: torch.Tensor, target: torch.Tensor) -> float:
        return float((self.actor(obs, mask).argmax(-1) == target).float().mean())

    # ---- training loop --------------------------------------------------------------------------

    @property
    def steps_per_update(self) -> int:
        return self.config.n_steps * self.config.n_envs

    def train(self, total_timesteps: int | None = None, resume_from: str | Path | None = None) -> list[dict]:
        """Train until ``total_timesteps`` env steps (default: config.total_timesteps).

        ``resume_from`` loads a checkpoint first and continues from its counters and weights, with fresh
        episodes (see ``_ensure_envs``). The learning-rate schedule always spans config.total_timesteps,
        so stopping early and resuming follows the same schedule. Returns one record per update of the
        whole run (losses, diagnostics, episode statistics), those before a resume from the checkpoint.
        """
        cfg = self.config
        if resume_from is not None:
            self.load(resume_from)
        if cfg.bc_coef and self.demonstrations is None:
            raise ValueError("MAPPOConfig.bc_coef > 0 needs demonstrations: call clone() before train()")
        total = cfg.total_timesteps if total_timesteps is None else total_timesteps
        end_update = math.ceil(total / self.steps_per_update)
        schedule_updates = math.ceil(cfg.total_timesteps / self.steps_per_update)
        writer = _summary_writer(cfg.log_dir)
        bar = tqdm(total=end_update * self.steps_per_update, initial=self.global_step, unit="step",
                   disable=not cfg.progress_bar, dynamic_ncols=True)
        try:
            while self.n_updates < end_update:
                if cfg.anneal_lr:
                    fraction = max(0.0, 1.0 - self.n_updates / schedule_updates)
                    self.actor_optimizer.param_groups[0]["lr"] = fraction * cfg.actor_lr
                    self.critic_optimizer.param_groups[0]["lr"] = fraction * cfg.critic_lr
                start = time.perf_counter()
                rollout = self.collect_rollout()
                rollout_end = time.perf_counter()
                stats = self.learn(rollout)
                self.n_updates += 1
                record = self._record(stats, rollout, rollout_end - start, time.perf_counter() - rollout_end)
                self.history.append(record)
                if writer is not None:
                    for key, value in record.items():
                        if key not in ("update", "global_step"):
                            writer.add_scalar(key, value, self.global_step)
                bar.update(self.steps_per_update)
                if "episode/return" in record:
                    bar.set_postfix(ret=f"{record['episode/return']:.2f}", kl=f"{stats['approx_kl']:.4f}")
                if cfg.checkpoint_dir and cfg.checkpoint_every and self.n_updates % cfg.checkpoint_every == 0:
                    self.save(Path(cfg.checkpoint_dir) / f"update_{self.n_updates:06d}.pt")
            if cfg.checkpoint_dir:
                self.save(Path(cfg.checkpoint_dir) / "last.pt")
        finally:
            bar.close()
            if writer is not None:
                writer.close()
        return self.history

    def _record(self, stats: dict, rollout: Rollout, rollout_time: float, learn_time: float) -> dict:
        record = {"update": self.n_updates, "global_step": self.global_step}
        record.update({f"losses/{k}": v for k, v in stats.items()})
        record["charts/actor_lr"] = self.actor_optimizer.param_groups[0]["lr"]
        record["charts/env_steps_per_s"] = self.steps_per_update / rollout_time  # while collecting
        # Agent-steps trained on per second of the whole update (collection + PPO epochs).
        record["charts/samples_per_s"] = len(rollout.advantages) / (rollout_time + learn_time)
        if rollout.episodes:
            record["episode/return"] = float(np.mean([ep["return"] for ep in rollout.episodes]))
            record["episode/length"] = float(np.mean([ep["length"] for ep in rollout.episodes]))
            metrics = defaultdict(list)
            for ep in rollout.episodes:
                for key, value in ep["metrics"].items():
                    metrics[key].append(value)
            record.update({f"episode_metrics/{k}": float(np.mean(v)) for k, v in metrics.items()})
        return record

    # ---- checkpoints ----------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Write networks, optimisers, value normaliser, counters, RNG and the update records, as tensors
        and plain containers only (``CHECKPOINT_FORMAT``), so that loading it cannot run code."""
        _write_checkpoint(path, {
            "config": dataclasses.asdict(self.config),
            "spec": dataclasses.asdict(self.spec),
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "value_normalizer": self.value_normalizer.state_dict(),
            "rng": self.rng.get_state(),
            "counters": {"global_step": self.global_step, "n_updates": self.n_updates, "n_episodes": self.n_episodes},
            "history": self.history,
        })

    def load(self, path: str | Path) -> None:
        """Restore a checkpoint written by ``save``; the config must match except runtime fields. The env
        copies restart their episodes (checkpoints hold no env state)."""
        checkpoint = _load_checkpoint(path)
        mine = dataclasses.asdict(self.config)
        theirs = checkpoint["config"]
        differing = sorted(k for k in mine
                           if k not in _RUNTIME_FIELDS and _as_tuple(mine[k]) != _as_tuple(theirs.get(k)))
        if differing:
            raise ValueError(f"checkpoint {path} was trained with a different config: "
                             + ", ".join(f"{k}={theirs.get(k)!r} (here {mine[k]!r})" for k in differing))
        if _spec(checkpoint, path) != self.spec:
            raise ValueError(f"checkpoint {path} was trained on a different environment: {checkpoint['spec']}")
        try:
            self.actor.load_state_dict(checkpoint["actor"])
            self.critic.load_state_dict(checkpoint["critic"])
            self.actor_optimizer.load_state_dict(checkpoint["actor_optimizer"])
            self.critic_optimizer.load_state_dict(checkpoint["critic_optimizer"])
            self.value_normalizer.load_state_dict(checkpoint["value_normalizer"])
            self.rng.set_state(checkpoint["rng"])
            counters = checkpoint["counters"]
            self.global_step, self.n_updates, self.n_episodes = (
                int(counters["global_step"]), int(counters["n_updates"]), int(counters["n_episodes"]))
        except (RuntimeError, KeyError, TypeError, ValueError) as err:
            raise ValueError(f"checkpoint {path} is damaged ({one_line(err)})") from None
        self.history = list(checkpoint["history"])
        self.close()

    def policy(self, deterministic: bool = False) -> MAPPOPolicy:
        """A frozen copy of the current actor, wrapped for evaluation."""
        return MAPPOPolicy(copy.deepcopy(self.actor).cpu(), self.spec, self.config.actor_agent_id, deterministic)


def _as_tuple(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


# Checkpoint files: torch.save of a dict of tensors and plain containers, which weights_only loading
# accepts; config and update records are JSON strings (so no numpy scalar slips in). Version 1 (no
# "format" key) also held numpy arrays and cloudpickled env snapshots: see convert_legacy_checkpoint.
CHECKPOINT_FORMAT, CHECKPOINT_VERSION = "masp-mappo", 2
_CHECKPOINT_KEYS = ("config", "spec", "actor", "critic", "actor_optimizer", "critic_optimizer", "value_normalizer",
                    "rng", "counters", "history")


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def _write_checkpoint(path: str | Path, checkpoint: dict) -> None:
    checkpoint = {**checkpoint, "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
                  "config": json.dumps(checkpoint["config"], default=_plain),
                  "history": json.dumps(checkpoint["history"], default=_plain)}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(checkpoint, path)


def _load_checkpoint(path: str | Path) -> dict:
    """A checkpoint ``save`` wrote, read without unpickling; config and records decoded."""
    try:
        checkpoint = load_tensors(existing_file(path, "checkpoint"))
    except PickledObjectsError as err:
        raise ValueError(f"{err}. A MAPPO checkpoint of an older masp holds such objects: if you trust the "
                         f"file, convert it with {CONVERT_HINT}") from None
    if not isinstance(checkpoint, dict) or "format" not in checkpoint:
        raise ValueError(f"{path}: not a MAPPO checkpoint of this masp (if it is an older masp's and you "
                         f"trust it, convert it with {CONVERT_HINT})")
    if checkpoint["format"] != CHECKPOINT_FORMAT or checkpoint.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"{path}: format {checkpoint['format']!r} version {checkpoint.get('version')!r}; "
                         f"this code reads {CHECKPOINT_FORMAT!r} version {CHECKPOINT_VERSION}")
    missing = [k for k in _CHECKPOINT_KEYS if k not in checkpoint]
    if missing:
        raise ValueError(f"checkpoint {path} is damaged (no {', '.join(missing)})")
    try:
        config, history = json.loads(checkpoint["config"]), json.loads(checkpoint["history"])
    except (TypeError, json.JSONDecodeError) as err:
        raise ValueError(f"checkpoint {path} is damaged ({one_line(err)})") from None
    if not isinstance(config, dict) or not isinstance(history, list):
        raise ValueError(f"checkpoint {path} is damaged (its config or update records have the wrong type)")
    return {**checkpoint, "config": config, "history": history}


def _spec(checkpoint: dict, path: str | Path) -> EnvSpec:
    try:
        return EnvSpec(**{**checkpoint["spec"], "agents": tuple(checkpoint["spec"]["agents"])})
    except (TypeError, KeyError) as err:
        raise ValueError(f"checkpoint {path} is damaged ({one_line(err)})") from None


def convert_legacy_checkpoint(old: str | Path, new: str | Path) -> None:
    """Rewrite a checkpoint of an older masp (format version 1) as this version's. This unpickles
    ``old``, which runs any code stored in it: convert only files you trust. Its env snapshots are
    dropped (a resume restarts episodes), and its update records are read back from the
    ``mappo_curves.csv`` beside it, where there is one."""
    old = existing_file(old, "checkpoint")
    try:
        legacy = torch.load(old, map_location="cpu", weights_only=False)
    except Exception as err:  # any unpickling failure: the file is not what it claims
        raise ValueError(f"{old}: not a readable torch checkpoint ({one_line(err)})") from None
    if not isinstance(legacy, dict) or "format" in legacy:
        raise ValueError(f"{old}: not a legacy (version 1) MAPPO checkpoint")
    missing = [k for k in _CHECKPOINT_KEYS if k != "history" and k not in legacy]
    if missing:
        raise ValueError(f"{old}: not a MAPPO checkpoint (no {', '.join(missing)})")
    history = _curve_records(old.parent / "mappo_curves.csv", int(legacy["counters"]["n_updates"]))
    _write_checkpoint(new, {**{k: legacy[k] for k in _CHECKPOINT_KEYS if k != "history"}, "history": history})


def _curve_records(curves: Path, n_updates: int) -> list[dict]:
    """The update records up to ``n_updates`` that ``masp.train.write_curves`` wrote to ``curves``."""
    if not curves.exists():
        return []
    with open(curves, newline="") as handle:
        records = [{k: int(v) if k in ("update", "global_step") else float(v) for k, v in row.items() if v != ""}
                   for row in csv.DictReader(handle)]
    return [r for r in records if r.get("update", n_updates + 1) <= n_updates]


def _summary_writer(log_dir: str | None) -> Any:
    if log_dir is None:
        return None
    from torch.utils.tensorboard import SummaryWriter  # imported lazily: it is slow and optional

    return SummaryWriter(log_dir)


# --------------------------------------------------------------------------------------------------
# Policies and evaluation
# --------------------------------------------------------------------------------------------------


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
        checkpoint = _load_checkpoint(path)
        try:
            config = MAPPOConfig(**checkpoint["config"])
        except (TypeError, ValueError) as err:
            raise ValueError(f"checkpoint {path} is damaged ({one_line(err)})") from None
        spec = _spec(checkpoint, path)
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
