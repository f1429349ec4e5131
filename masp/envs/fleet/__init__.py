"""The array core of stop-action fleets: B copies x N vehicles x P passengers stepped as numpy arrays
(``state``: the layout; ``motion``, ``demand``, ``dynamics``, ``observation``, ``metrics``: the step; ``spec``:
which configs it covers), equal step for step to ``masp/envs/shuttle``; ``vector``: its batched face,
``shuttle_v0.vector_env``; ``parallel``: its PettingZoo face of one copy, ``shuttle_v0.parallel_env(...,
backend="core")``."""

from .parallel import FleetParallelEnv
from .vector import FleetVectorEnv

__all__ = ["FleetParallelEnv", "FleetVectorEnv"]
