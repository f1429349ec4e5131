"""The shuttle environment, one concern per file (config, types, demand, dynamics, guidance,
observation, reward, metrics, viewer) tied together in ``env.py``; the named benchmark tasks in ``tasks.py``."""

from .config import Quirks, ShuttleConfig, build_config
from .env import ShuttleParallelEnv
from .tasks import TASKS, Task

__all__ = ["TASKS", "Quirks", "ShuttleConfig", "ShuttleParallelEnv", "Task", "build_config"]
