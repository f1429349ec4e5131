"""MAPPOConfig: every knob of the trainer, checked when the config is made."""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import dataclass

import torch

from masp.core import validation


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
    # Where the rollout's copies come from: "core" the env's batched array face (every copy stepped at once;
    # the fleet's ``vector_env``), "torch" that face on torch tensors on ``device`` (the grid's fleets: the env
    # beside the nets on a GPU), "objects" one PettingZoo env per copy (``vectorization`` applies to these
    # only), "auto" the batched face where the env has one covering its options. Same seeds, same results.
    env_backend: str = "auto"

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
        validation.plain_fields(self)  # numpy scalars (a sweep's samples) kept as Python ones
        # YAML and JSON give lists; a tuple keeps the config hashable and comparable.
        if isinstance(self.hidden_sizes, list):
            self.hidden_sizes = tuple(self.hidden_sizes)
        _check(self)


def _check(config: MAPPOConfig) -> None:
    """Every field's check; an error names it as ``mappo.<field>`` (masp.core.validation's one shape)."""

    def where(name: str) -> str:
        return f"mappo.{name}"

    for name, minimum, limit in (
        ("total_timesteps", 1, validation.TIMESTEPS),
        ("n_envs", 1, validation.ENV_COPIES),
        ("n_steps", 1, validation.ROLLOUT_STEPS),
        ("n_epochs", 1, validation.EPOCHS),
        ("n_minibatches", 1, validation.BATCH),
        ("critic_warmup_updates", 0, validation.UPDATES),
        ("checkpoint_every", 0, validation.UPDATES),
    ):
        validation.integer(where(name), getattr(config, name), minimum, limit)
    validation.seed(where("seed"), config.seed)  # copy i resets with seed + i: a negative one fails there
    validation.integer(where("n_workers"), config.n_workers, 1, validation.WORKERS, optional=True)
    validation.integer(where("torch_threads"), config.torch_threads, 1, validation.THREADS, optional=True)
    for name, choices in (
        ("vectorization", ("sync", "subproc")),
        ("env_backend", ("auto", "core", "torch", "objects")),
        ("start_method", mp.get_all_start_methods()),
        ("activation", ("relu", "tanh")),
        ("critic_input", ("state", "agent_specific")),
    ):
        validation.choice(where(name), getattr(config, name), choices)
    for name in ("gamma", "gae_lambda"):
        validation.number(where(name), getattr(config, name), 0.0, 1.0)
    for name in ("clip_coef", "value_clip_coef", "actor_lr", "critic_lr", "adam_eps", "max_grad_norm"):
        validation.number(where(name), getattr(config, name), 0.0, open_low=True)
    for name in ("ent_coef", "bc_coef"):
        validation.number(where(name), getattr(config, name), 0.0)
    validation.number(where("huber_delta"), config.huber_delta, 0.0, open_low=True, optional=True)
    validation.widths(where("hidden_sizes"), config.hidden_sizes)
    for name in (
        "clip_value_loss",
        "normalize_advantages",
        "value_normalization",
        "anneal_lr",
        "actor_agent_id",
        "progress_bar",
    ):
        validation.flag(where(name), getattr(config, name))
    try:
        torch.device(config.device)
    except (RuntimeError, TypeError):
        validation.fail(where("device"), "a torch device", config.device)


# Fields that change how a run is executed or how long it lasts, not what it computes: a checkpoint may
# be resumed under different values of these.
RUNTIME_FIELDS = frozenset(
    {
        "total_timesteps",
        "vectorization",
        "env_backend",
        "n_workers",
        "start_method",
        "device",
        "torch_threads",
        "log_dir",
        "checkpoint_dir",
        "checkpoint_every",
        "progress_bar",
    }
)


def check_rollout_memory(config: MAPPOConfig, n_agents: int, obs_dim: int, state_dim: int, n_actions: int) -> None:
    """The rollout buffers of one update (``MAPPO.collect_rollout``: each agent's observation, mask and
    critic input, action, log-probability, value, reward, advantage and return per step of every env copy)
    must fit in ``validation.MAX_BYTES``; the error names the fields that size them."""
    critic_dim = state_dim + (n_agents + obs_dim if config.critic_input == "agent_specific" else 0)
    per_agent_step = 4 * obs_dim + n_actions + 4 * critic_dim + 8 + 4 * 5
    validation.within_memory(
        "one update's rollout buffers",
        config.n_steps * config.n_envs * n_agents * per_agent_step,
        {"mappo.n_steps": config.n_steps, "mappo.n_envs": config.n_envs, "env.n_shuttles": n_agents},
    )
