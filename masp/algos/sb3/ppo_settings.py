"""The PPO hyper-parameters that masp's configs name as SB3 does, declared and read off a config in one place
(GAIL -> PPO stages and IPPO build their SB3 ``PPO`` with them)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from masp.core import validation


@dataclass
class PPOSettings:
    """The PPO fields of a config, with SB3's defaults: GAIL's stages (``masp.algos.gail.config.StageConfig``)
    and IPPO's config (``masp.algos.ippo.IPPOConfig``, with defaults of its own) derive from it, and each
    checks them as the rest of its config."""

    learning_rate: float = 3e-4
    n_steps: int = 2048
    batch_size: int = 64
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0


PPO_SETTINGS = tuple(f.name for f in fields(PPOSettings))


def ppo_settings(config: Any, extra: tuple[str, ...] = ()) -> dict[str, Any]:
    """``PPO(...)`` keyword arguments from a config's fields of the same names."""
    return {name: getattr(config, name) for name in (*PPO_SETTINGS, *extra)}


def check_rollout_memory(samples: int, obs_dim: int, causes: dict[str, Any]) -> None:
    """SB3's rollout buffer of ``samples`` (n_steps times the vector slots: float32 observations and seven
    scalars each, copied once more when flattened for the update) must fit in ``validation.MAX_BYTES``;
    ``causes``: the config fields that size it, named in the error."""
    validation.within_memory("SB3's rollout buffer", 8 * samples * (obs_dim + 7), causes)
