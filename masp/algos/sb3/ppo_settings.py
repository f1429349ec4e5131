"""The PPO hyper-parameters that masp's configs name as SB3 does, read off a config in one place
(GAIL -> PPO stages and IPPO build their SB3 ``PPO`` with them)."""

from __future__ import annotations

from typing import Any

from masp.core import validation

PPO_SETTINGS = ("learning_rate", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "clip_range", "ent_coef")


def ppo_settings(config: Any, extra: tuple[str, ...] = ()) -> dict[str, Any]:
    """``PPO(...)`` keyword arguments from a config's fields of the same names."""
    return {name: getattr(config, name) for name in (*PPO_SETTINGS, *extra)}


def check_rollout_memory(samples: int, obs_dim: int, causes: dict[str, Any]) -> None:
    """SB3's rollout buffer of ``samples`` (n_steps times the vector slots: float32 observations and seven
    scalars each, copied once more when flattened for the update) must fit in ``validation.MAX_BYTES``;
    ``causes``: the config fields that size it, named in the error."""
    validation.within_memory("SB3's rollout buffer", 8 * samples * (obs_dim + 7), causes)
