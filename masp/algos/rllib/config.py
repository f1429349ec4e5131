"""RLlibConfig: the ``rllib:`` section of a training config, checked before any Ray work."""

from __future__ import annotations

from dataclasses import dataclass

from masp.core import validation


@dataclass
class RLlibConfig:
    """The knobs of an RLlib PPO run. Step counts are env steps (one step moves every shuttle), as in MAPPO."""

    total_timesteps: int = 200_000  # env steps sampled over the run
    # Scale: env runner actors sampling in parallel (0: sample in the driver), each stepping its own env copies.
    num_env_runners: int = 2
    num_envs_per_env_runner: int = 1
    num_cpus_per_env_runner: int = 1
    # Learners: 0 updates in the driver; on a cluster, 1 or more learner actors, each with its own GPU share.
    num_learners: int = 0
    num_gpus_per_learner: float = 0
    # None: the cores of this machine for a local Ray; ignored when --address joins a running cluster.
    num_cpus: int | None = None

    train_batch_size: int = 4000  # env steps per update (each gives one sample per shuttle)
    minibatch_size: int = 1000  # shuttle samples per SGD minibatch
    num_epochs: int = 5
    lr: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_coef: float = 0.2
    # RLlib's vf_clip_param: the squared value error is clipped at this. RLlib's own default, 10, stops the critic
    # learning from any error over 3.2 on returns in the tens (docs/rllib.md): masp's is high enough never to bind.
    vf_clip: float = 1e6
    vf_coef: float = 0.5
    ent_coef: float = 0.01
    kl_coef: float = 0.2  # RLlib's adaptive KL penalty, its starting weight (RLlib's default); 0: clipping only
    max_grad_norm: float = 10.0

    hidden_sizes: tuple[int, ...] = (128, 128)  # the actor's and the critic's
    activation: str = "relu"  # "relu" or "tanh"

    seed: int = 0
    checkpoint_every: int = 10  # training iterations between checkpoints; 0: only the final one

    def __post_init__(self) -> None:
        validation.plain_fields(self)  # numpy scalars kept as Python ones
        # YAML gives lists; a tuple keeps the config hashable and comparable.
        if isinstance(self.hidden_sizes, list):
            self.hidden_sizes = tuple(self.hidden_sizes)
        _check(self)


def _check(config: RLlibConfig) -> None:
    """Every field's check; an error names it as ``rllib.<field>`` (masp.core.validation's one shape)."""
    for name, minimum, limit in (
        ("total_timesteps", 1, validation.TIMESTEPS),
        ("num_env_runners", 0, validation.WORKERS),
        ("num_envs_per_env_runner", 1, validation.ENV_COPIES),
        ("num_cpus_per_env_runner", 1, validation.CPUS),
        ("num_learners", 0, validation.WORKERS),
        ("train_batch_size", 1, validation.BATCH),
        ("minibatch_size", 1, validation.BATCH),
        ("num_epochs", 1, validation.EPOCHS),
        ("checkpoint_every", 0, validation.UPDATES),
    ):
        validation.integer(f"rllib.{name}", getattr(config, name), minimum, limit)
    validation.seed("rllib.seed", config.seed)
    validation.integer("rllib.num_cpus", config.num_cpus, 1, validation.CPUS, optional=True)
    validation.number("rllib.num_gpus_per_learner", config.num_gpus_per_learner, 0, validation.WORKERS.value)
    for name in ("gamma", "gae_lambda"):
        validation.number(f"rllib.{name}", getattr(config, name), 0.0, 1.0)
    for name in ("lr", "clip_coef", "vf_clip", "max_grad_norm"):
        validation.number(f"rllib.{name}", getattr(config, name), 0.0, open_low=True)
    for name in ("vf_coef", "ent_coef", "kl_coef"):
        validation.number(f"rllib.{name}", getattr(config, name), 0.0)
    validation.widths("rllib.hidden_sizes", config.hidden_sizes)
    validation.choice("rllib.activation", config.activation, ("relu", "tanh"))
