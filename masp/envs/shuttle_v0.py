"""PettingZoo module face of the shuttle environment: ``parallel_env``, ``env`` (AEC), ``raw_env``, and the
batched ``vector_env`` on the array core.

>>> from masp.envs import shuttle_v0
>>> env = shuttle_v0.parallel_env(preset="paper", faithful=True)
>>> fleet = shuttle_v0.parallel_env(task="fleet_n4")  # a named benchmark task: shuttle_v0.TASKS
>>> fleets = shuttle_v0.vector_env(task="fleet_n4", num_envs=64)  # 64 copies as arrays [64, 4, ...]
"""

from __future__ import annotations

from pettingzoo.utils import parallel_to_aec, wrappers

from .fleet.vector import FleetVectorEnv
from .shuttle.env import ShuttleParallelEnv
from .shuttle.tasks import TASKS

metadata = ShuttleParallelEnv.metadata
__all__ = ["TASKS", "env", "metadata", "parallel_env", "raw_env", "vector_env"]


def parallel_env(**kwargs) -> ShuttleParallelEnv:
    return ShuttleParallelEnv(**kwargs)


def raw_env(**kwargs):
    """The AEC view of the parallel env, without PettingZoo's checking wrappers."""
    return parallel_to_aec(parallel_env(**kwargs))


def env(**kwargs):
    aec = raw_env(**kwargs)
    return wrappers.OrderEnforcingWrapper(aec)


def vector_env(task: str | None = None, num_envs: int = 1, network=None, **options) -> FleetVectorEnv:
    """``num_envs`` copies of a stop-action fleet stepped as arrays with leading axes [B, N]; copy b plays what
    ``parallel_env(task=task, **options)`` plays with seed s + b after ``reset(seed=s)``. Options the array core
    does not cover are refused in one line naming them (``masp.envs.fleet.spec``). With ``network`` (a
    ``masp.networks.RoadNetwork``) the fleet drives on it (docs/fleet-core.md, "On a road network")."""
    return FleetVectorEnv(task=task, num_envs=num_envs, network=network, **options)
