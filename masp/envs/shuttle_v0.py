"""PettingZoo module face of the shuttle environment: ``parallel_env``, ``env`` (AEC), ``raw_env``, and the
batched ``vector_env`` on the array core.

>>> from masp.envs import shuttle_v0
>>> env = shuttle_v0.parallel_env(preset="paper", faithful=True)
>>> fleet = shuttle_v0.parallel_env(task="fleet_n4")  # a named benchmark task: shuttle_v0.TASKS
>>> fleets = shuttle_v0.vector_env(task="fleet_n4", num_envs=64)  # 64 copies as arrays [64, 4, ...]
>>> one = shuttle_v0.parallel_env(task="fleet_n4", backend="core")  # parallel_env's API on the array core
>>> # shuttle_v0.torchrl_env(task="fleet_n4", num_envs=64): the batched core as a TorchRL env (the torchrl extra)
"""

from __future__ import annotations

from pettingzoo.utils import parallel_to_aec, wrappers

from masp.core import validation

from .fleet.parallel import FleetParallelEnv
from .fleet.spec import core_config
from .fleet.vector import FleetVectorEnv
from .shuttle.config import ShuttleConfig, build_config
from .shuttle.env import ShuttleParallelEnv
from .shuttle.tasks import TASKS, on_network

metadata = ShuttleParallelEnv.metadata
__all__ = [
    "TASKS",
    "drives_on_network",
    "env",
    "metadata",
    "parallel_env",
    "raw_env",
    "task_config",
    "torchrl_env",
    "vector_env",
]


BACKENDS = ("auto", "objects", "core")


def drives_on_network(options: dict) -> bool:
    """Whether the env of ``options`` (``parallel_env``'s keywords) drives on a road network: a ``network``, or a
    task with one; only the array core plays those."""
    return options.get("network") is not None or on_network(options.get("task"))


def parallel_env(backend: str = "auto", **kwargs) -> ShuttleParallelEnv | FleetParallelEnv:
    """The env of ``kwargs`` (``ShuttleParallelEnv``'s options, and ``network``/``start_nodes`` on a road
    network). ``backend="objects"``: the per-object env, every option, on the grid; ``"core"``: the same API and
    outputs on one copy of the array core (``FleetParallelEnv``), for the options it covers (others refused in
    one line naming them, as ``vector_env`` refuses them), with no ``reset(options={"scenario": ...})``, on the
    grid or a road network. ``"auto"`` (the default) takes the core on a road network (a ``network`` or a network
    task such as ``"fleet_n1000"``), which only the core drives, and the per-object env on the grid: at one copy
    the core is not faster than the per-object env on every fleet task (``benchmarks/fleet_parallel_speed.py``)."""
    validation.choice("backend", backend, BACKENDS)
    networked = drives_on_network(kwargs)
    if networked and backend == "objects":
        raise ValueError("backend='objects' drives the grid only: a road network needs backend='core' (or 'auto')")
    if backend == "auto":
        backend = "core" if networked else "objects"
    return FleetParallelEnv(**kwargs) if backend == "core" else ShuttleParallelEnv(**kwargs)


def task_config(task: str) -> ShuttleConfig:
    """The config of the named task ``task``, on the grid or on its road network (the array core's reading)."""
    validation.choice("task", task, tuple(TASKS))
    return core_config(task=task, on_network=True) if on_network(task) else build_config(task=task)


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


def torchrl_env(task: str | None = None, num_envs: int = 1, device="cpu", backend: str = "numpy", **options):
    """``vector_env(task, num_envs, **options)`` as a TorchRL ``EnvBase`` of batch size [num_envs], with the
    vehicles in the group ``"agents"`` (``masp.envs.torchrl.TorchRLFleetEnv``; docs/fleet-core.md, "The TorchRL
    face"); ``backend="torch"`` steps the grid's core itself as tensors on ``device``. Needs the ``torchrl``
    extra; imported here only when called, so that this module never imports torch."""
    try:
        from .torchrl import TorchRLFleetEnv
    except ImportError as error:
        raise ImportError(f'torchrl_env needs the torchrl extra: pip install "masp[torchrl]" ({error})') from error
    return TorchRLFleetEnv(task=task, num_envs=num_envs, device=device, backend=backend, **options)
