"""DARP on the shuttle environment's Manhattan grid, solved with the OR-Tools DARP solver.

Travel time equals Manhattan distance (one cell per step), service takes no time, and a request's
release time is the earliest time it can be picked up.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from masp.algos.darp.problem import DarpProblem, DarpSolveError, DarpSolverConfig
from masp.algos.darp.requests import Cell, GridRequest
from masp.algos.darp.solver import solve_darp
from masp.networks.travel import MANHATTAN, Travel

# Six requests are tiny for OR-Tools: 100 ruin-and-recreate steps (about 0.3 s) reach the distance optimum
# of each of the paper's logged demands and of 500 seeded paper episodes (checked against the exact solver;
# 30 steps miss it on 2 of the 500), where the published model spent 30 s. A step budget, not a time limit,
# so that the same demand always gets the same tour. Grid distances are integers, so no scaling is needed.
GRID_CONFIG = DarpSolverConfig(lns_iterations=100, scale=1)
# Steps under the service-time objective are several times slower: 60 take about the second that
# offline_service had before on a paper-size demand.
SERVICE_LNS_ITERATIONS = 60
PAPER_DEPOT: Cell = (5, 5)
PAPER_CAPACITY = 6


@dataclass(frozen=True)
class GridDarpSolution:
    """Per-request times and vehicle, and per-vehicle visit order as (request, "pickup"|"dropoff").

    Times are the solver's schedule. Under the distance objective waiting is free, so a vehicle
    may idle where an earlier pickup would have been possible (as in the published model).
    """

    requests: tuple[GridRequest, ...]
    pickup_time: list[int]
    dropoff_time: list[int]
    vehicle: list[int]
    sequences: list[list[tuple[int, str]]]
    vehicle_distance: list[int]

    @property
    def route_distance(self) -> int:
        """Total distance driven by all vehicles (including the return leg of closed routes)."""
        return sum(self.vehicle_distance)

    @property
    def waits(self) -> list[int]:
        return [pick - r.release_time for pick, r in zip(self.pickup_time, self.requests, strict=True)]

    @property
    def in_vehicle(self) -> list[int]:
        return [drop - pick for pick, drop in zip(self.pickup_time, self.dropoff_time, strict=True)]

    @property
    def mean_wait(self) -> float:
        """W: mean of pickup - release."""
        return float(np.mean(self.waits))

    @property
    def mean_in_vehicle(self) -> float:
        """IV: mean of drop-off - pickup."""
        return float(np.mean(self.in_vehicle))

    @property
    def mean_service_time(self) -> float:
        """W + IV: mean of drop-off - release."""
        return self.mean_wait + self.mean_in_vehicle


def solve_grid_darp(
    requests: Sequence[GridRequest],
    starts: Sequence[Cell],
    capacity: int,
    *,
    objective: str = "distance",
    open_routes: bool = False,
    horizon: int | None = None,
    config: DarpSolverConfig | None = None,
    travel: Travel = MANHATTAN,
) -> GridDarpSolution:
    """Route one vehicle per start cell; closed routes return to their start cell.

    ``horizon`` bounds every service time (None: no bound). ``travel`` times the legs: the grid's
    Manhattan distances, or a road network's travel times (``masp.networks.travel``; the places are then
    its node ids). Raises DarpSolveError if no solution serves every request.
    """
    requests = tuple(requests)  # none is a valid demand: every vehicle stays at its start
    config = dataclasses.replace(config or GRID_CONFIG, objective=objective)
    problem = _grid_problem(requests, list(starts), capacity, open_routes, horizon, travel)
    solution = solve_darp(problem, config)
    if not solution.feasible:
        raise DarpSolveError(f"no solution serving every request: {solution.status}")
    n = len(requests)
    pickup_time, dropoff_time, vehicle = [0] * n, [0] * n, [0] * n
    sequences = []
    for v, route in enumerate(solution.routes):
        sequences.append([(node % n, "pickup" if node < n else "dropoff") for node in route])
        for node in route:
            times = pickup_time if node < n else dropoff_time
            times[node % n] = round(solution.begin[node])
            vehicle[node % n] = v
    return GridDarpSolution(
        requests=requests,
        pickup_time=pickup_time,
        dropoff_time=dropoff_time,
        vehicle=vehicle,
        sequences=sequences,
        vehicle_distance=[
            _distance(requests, start, seq, open_routes, travel) for start, seq in zip(starts, sequences)
        ],
    )


def paper_darp(requests: Sequence[GridRequest], config: DarpSolverConfig | None = None) -> GridDarpSolution:
    """The published offline DARP: one vehicle, closed route at (5, 5), capacity 6, distance objective.

    Its only time limits are the release times and the published horizon
    ``max(100, last release + sum of direct trip distances + 100)``; the requests' own wait and ride
    limits are not part of that model and are ignored.
    """
    plain = [GridRequest(r.origin, r.destination, r.release_time) for r in requests]
    last_release = max((r.release_time for r in plain), default=0)
    horizon = max(100, last_release + sum(r.trip_distance for r in plain) + 100)
    return solve_grid_darp(plain, [PAPER_DEPOT], PAPER_CAPACITY, horizon=horizon, config=config)


def _grid_problem(
    requests: tuple[GridRequest, ...],
    starts: list[Cell],
    capacity: int,
    open_routes: bool,
    horizon: int | None,
    travel: Travel,
) -> DarpProblem:
    """Nodes: pickups 0..n-1, drop-offs n..2n-1, then one start node per vehicle."""
    n = len(requests)
    cells = [r.origin for r in requests] + [r.destination for r in requests] + starts
    times = travel.matrix(cells)
    release = np.array([r.release_time for r in requests], dtype=float)
    latest = math.inf if horizon is None else float(horizon)
    start_nodes = tuple(range(2 * n, 2 * n + len(starts)))
    return DarpProblem(
        travel=times,
        service_time=np.zeros(len(cells)),
        load=np.array([1] * n + [-1] * n + [0] * len(starts)),
        tw_start=np.concatenate([release, release, np.zeros(len(starts))]),
        tw_end=np.full(len(cells), latest),
        pickups=tuple(range(n)),
        dropoffs=tuple(range(n, 2 * n)),
        starts=start_nodes,
        ends=None if open_routes else start_nodes,
        capacity=capacity,
        max_ride=np.array([math.inf if r.max_ride is None else r.max_ride for r in requests], dtype=float),
        release=release,
        max_wait=np.array([math.inf if r.max_wait is None else r.max_wait for r in requests], dtype=float),
        vehicle=tuple(r.vehicle for r in requests) if any(r.vehicle is not None for r in requests) else None,
    )


def _distance(
    requests: tuple[GridRequest, ...], start: Cell, sequence: list[tuple[int, str]], open_route: bool, travel: Travel
) -> int:
    cells = [start] + [requests[r].origin if kind == "pickup" else requests[r].destination for r, kind in sequence]
    if not open_route and sequence:
        cells.append(start)
    return sum(travel.time(a, b) for a, b in itertools.pairwise(cells))
