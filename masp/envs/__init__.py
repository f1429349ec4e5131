"""masp environments. This package needs only numpy, gymnasium and pettingzoo (matplotlib to render).

Importing it registers the single-shuttle Gymnasium view as ``masp/Shuttle-v0``:
``gymnasium.make("masp/Shuttle-v0", preset="paper", faithful=True)``.
"""

import gymnasium

from . import shuttle_v0
from .gym import ShuttleGymEnv

if "masp/Shuttle-v0" not in gymnasium.registry:
    # the env ends its own episodes (truncation at max_cycles), so no TimeLimit wrapper on top
    gymnasium.register("masp/Shuttle-v0", entry_point="masp.envs.gym:ShuttleGymEnv", disable_env_checker=True)

__all__ = ["ShuttleGymEnv", "shuttle_v0"]
