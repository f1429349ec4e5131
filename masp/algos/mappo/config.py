"""MAPPOConfig: every knob of the trainer, checked when the config is made."""

from __future__ import annotations

import math
import multiprocessing as mp
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch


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
RUNTIME_FIELDS = frozenset({"total_timesteps", "vectorization", "n_workers", "start_method", "device",
                            "torch_threads", "log_dir", "checkpoint_dir", "checkpoint_every", "progress_bar"})
