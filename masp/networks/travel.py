"""How long a vehicle takes between two places: what the planners and routing solvers route with.

A place is whatever the world names its stops by: an (x, y) cell on the env's grid, a node id on a road
network. ``MANHATTAN`` is the grid's rule (one cell a step, any shortest way: the per-object env's open grid);
``NetworkTravel`` reads a road network's shortest travel times. A planner asks ``world.travel``, so that the
same dispatcher routes on the grid and on any network (``masp.algos.planners``).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from .network import RoadNetwork


class Travel(Protocol):
    def time(self, a: Any, b: Any) -> int:
        """Steps from place ``a`` to place ``b`` on a shortest way."""

    def matrix(self, places: list) -> np.ndarray:
        """[P, P] float64 ``time`` between every pair of ``places`` (a routing solver's travel matrix)."""


class ManhattanTravel:
    """The grid's cells (x, y): one cell a step, so the time is the Manhattan distance."""

    def time(self, a: tuple[int, int], b: tuple[int, int]) -> int:
        return abs(a[0] - b[0]) + abs(a[1] - b[1])

    def matrix(self, places: list[tuple[int, int]]) -> np.ndarray:
        cells = np.array(places, dtype=np.int64).reshape(-1, 2)
        return np.abs(cells[:, None, :] - cells[None, :, :]).sum(-1).astype(float)

    def __repr__(self) -> str:
        return "MANHATTAN"


MANHATTAN = ManhattanTravel()


class NetworkTravel:
    """A road network's node ids: the shortest travel times (``RoadNetwork.travel_times``, made once)."""

    def __init__(self, network: RoadNetwork) -> None:
        if not isinstance(network, RoadNetwork):
            raise ValueError(f"network must be a masp.networks.RoadNetwork, got {type(network).__name__}")
        self.network = network

    def time(self, a: int, b: int) -> int:
        return int(self.network.travel_times[a, b])

    def matrix(self, places: list[int]) -> np.ndarray:
        nodes = np.asarray(places, dtype=np.int64)
        return self.network.travel_times[np.ix_(nodes, nodes)].astype(float)

    def __repr__(self) -> str:
        return f"NetworkTravel({self.network!r})"
