"""The PPO hyper-parameters that masp's configs name as SB3 does, read off a config in one place
(GAIL -> PPO stages and IPPO build their SB3 ``PPO`` with them)."""

from __future__ import annotations

from typing import Any

PPO_SETTINGS = ("learning_rate", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "clip_range", "ent_coef")


def ppo_settings(config: Any, extra: tuple[str, ...] = ()) -> dict[str, Any]:
    """``PPO(...)`` keyword arguments from a config's fields of the same names."""
    return {name: getattr(config, name) for name in (*PPO_SETTINGS, *extra)}
