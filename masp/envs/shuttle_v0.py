"""PettingZoo module face of the shuttle environment: ``parallel_env``, ``env`` (AEC), ``raw_env``.

>>> from masp.envs import shuttle_v0
>>> env = shuttle_v0.parallel_env(preset="paper", faithful=True)
>>> fleet = shuttle_v0.parallel_env(task="fleet_n4")  # a named benchmark task: shuttle_v0.TASKS
"""

from __future__ import annotations

from pettingzoo.utils import parallel_to_aec, wrappers

from .shuttle.env import ShuttleParallelEnv
from .shuttle.tasks import TASKS

metadata = ShuttleParallelEnv.metadata
__all__ = ["TASKS", "env", "metadata", "parallel_env", "raw_env"]


def parallel_env(**kwargs) -> ShuttleParallelEnv:
    return ShuttleParallelEnv(**kwargs)


def raw_env(**kwargs):
    """The AEC view of the parallel env, without PettingZoo's checking wrappers."""
    return parallel_to_aec(parallel_env(**kwargs))


def env(**kwargs):
    aec = raw_env(**kwargs)
    return wrappers.OrderEnforcingWrapper(aec)
