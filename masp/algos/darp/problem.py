"""What the OR-Tools dial-a-ride solver takes and gives: ``DarpProblem`` (an explicit node set, its requests,
vehicles and limits), ``DarpSolverConfig`` (the search and its budget), ``DarpSolution`` (routes and
schedules), and the problem of a Cordeau instance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ortools.constraint_solver import routing_enums_pb2

from masp.algos.darp.instance import DarpInstance
from masp.core import validation

OBJECTIVES = ("distance", "service_time", "makespan")

# Restarts begin from these first solutions in turn (after the configured one): guided local search
# stalls on DARP after a while, and a fresh start from a different construction pays off more.
FIRST_SOLUTION_PORTFOLIO = ("PARALLEL_CHEAPEST_INSERTION", "LOCAL_CHEAPEST_COST_INSERTION", "LOCAL_CHEAPEST_INSERTION")

# Metaheuristics that end by themselves; the others search until a solution or time limit.
SELF_ENDING_METAHEURISTICS = ("GREEDY_DESCENT",)


@dataclass(frozen=True)
class DarpSolverConfig:
    first_solution_strategy: str = "PARALLEL_CHEAPEST_INSERTION"
    local_search_metaheuristic: str = "GUIDED_LOCAL_SEARCH"
    # Ruin-and-recreate steps after the first local optimum: the search budget (``masp.algos.darp.solver``).
    # 100 steps: 0.24% above the best-known costs on average on the Cordeau 'a' set, 0.88% at worst
    # (benchmarks/darp_cordeau.py), in 4 s (16 requests) to about 4 min (96 requests) on one core.
    lns_iterations: int = 100
    # Stop each OR-Tools search after this many solutions (None: no cap); the budget of a metaheuristic
    # search without LNS.
    solution_limit: int | None = None
    # Wall-clock cap on the whole solve (None: none). A safety net only: when it binds, the result
    # depends on machine speed and load, so identical calls may differ.
    time_limit_s: float | None = None
    scale: int = 1000  # times and distances are multiplied by this and rounded to integers
    objective: str = "distance"
    log_search: bool = False
    restarts: int = 1  # searches from different first solutions; the best is kept
    # Ruin-and-recreate after the first local optimum (``masp.algos.darp.solver``); the first solutions
    # are then improved by greedy descent and local_search_metaheuristic is not used.
    lns: bool = True
    seed: int = 0  # of the LNS's random choices

    def __post_init__(self) -> None:
        validation.choice(
            "darp.first_solution_strategy",
            self.first_solution_strategy,
            sorted(routing_enums_pb2.FirstSolutionStrategy.Value.keys()),
        )
        validation.choice(
            "darp.local_search_metaheuristic",
            self.local_search_metaheuristic,
            sorted(routing_enums_pb2.LocalSearchMetaheuristic.Value.keys()),
        )
        validation.number("darp.time_limit_s", self.time_limit_s, 0, open_low=True, optional=True)
        validation.integer("darp.lns_iterations", self.lns_iterations, 0)
        validation.integer("darp.scale", self.scale, 1)
        validation.choice("darp.objective", self.objective, OBJECTIVES)
        validation.integer("darp.solution_limit", self.solution_limit, 1, optional=True)
        validation.integer("darp.restarts", self.restarts, 1, len(self.first_solutions()))
        if (
            not self.lns
            and self.local_search_metaheuristic not in SELF_ENDING_METAHEURISTICS
            and self.solution_limit is None
            and self.time_limit_s is None
        ):
            raise ValueError(
                f"lns=False with {self.local_search_metaheuristic} searches forever: set solution_limit "
                "(deterministic) or time_limit_s"
            )

    def first_solutions(self) -> list[str]:
        """The configured first-solution strategy, then the rest of the portfolio."""
        others = [s for s in FIRST_SOLUTION_PORTFOLIO if s != self.first_solution_strategy]
        return [self.first_solution_strategy, *others]


@dataclass(frozen=True, eq=False)
class DarpProblem:
    """A DARP on an explicit node set.

    Node arrays are indexed by node id. Request ``r`` is picked up at ``pickups[r]`` and dropped off
    at ``dropoffs[r]``; its ride time, measured from the end of pickup service, is at most
    ``max_ride[r]``, and its pickup starts at most ``max_wait[r]`` after ``release[r]`` (``inf``:
    unbounded). Vehicle ``v`` starts at node ``starts[v]`` and, for closed routes, ends at
    ``ends[v]`` (may equal the start node); ``ends=None`` means open routes that finish at their last
    drop-off. Travel time equals distance. Vehicles may leave their start late.
    """

    travel: np.ndarray
    service_time: np.ndarray
    load: np.ndarray
    tw_start: np.ndarray
    tw_end: np.ndarray
    pickups: tuple[int, ...]
    dropoffs: tuple[int, ...]
    starts: tuple[int, ...]
    ends: tuple[int, ...] | None
    capacity: int
    max_ride: np.ndarray
    release: np.ndarray
    max_wait: np.ndarray
    max_route_duration: float = math.inf
    vehicle: tuple[int | None, ...] | None = None  # per request: the only vehicle allowed to serve it

    def __post_init__(self) -> None:
        n_nodes, n_requests = len(self.travel), len(self.pickups)
        if self.travel.shape != (n_nodes, n_nodes):
            raise ValueError(f"travel must be a square matrix, got shape {self.travel.shape}")
        for name in ("service_time", "load", "tw_start", "tw_end"):
            if len(getattr(self, name)) != n_nodes:
                raise ValueError(f"{name} has {len(getattr(self, name))} entries, expected {n_nodes} nodes")
        for name in ("dropoffs", "max_ride", "release", "max_wait"):
            if len(getattr(self, name)) != n_requests:
                raise ValueError(f"{name} has {len(getattr(self, name))} entries, expected {n_requests} requests")
        if not self.starts:
            raise ValueError("at least one vehicle is needed")
        if self.ends is not None and len(self.ends) != len(self.starts):
            raise ValueError(f"{len(self.ends)} end nodes for {len(self.starts)} vehicles")
        if np.any(self.load[list(self.pickups)] > self.capacity):
            raise ValueError("infeasible: a request's load exceeds the vehicle capacity")
        if self.vehicle is not None:
            if len(self.vehicle) != n_requests:
                raise ValueError(f"vehicle has {len(self.vehicle)} entries, expected {n_requests} requests")
            bad = [v for v in self.vehicle if v is not None and not 0 <= v < len(self.starts)]
            if bad:
                raise ValueError(f"requests pinned to vehicle(s) {bad}, but there are {len(self.starts)} vehicles")

    @property
    def n_requests(self) -> int:
        return len(self.pickups)

    @property
    def n_vehicles(self) -> int:
        return len(self.starts)


@dataclass(frozen=True)
class DarpSolution:
    """Routes as node ids per vehicle (depots left out) and their schedule.

    ``begin`` maps each visited node to its service start time; ``departure``/``finish`` give each
    vehicle's start and end times. ``cost`` is the total distance in floating point. ``dropped``
    lists requests the solver left unserved: such a solution is not feasible.
    """

    routes: list[list[int]]
    begin: dict[int, float]
    departure: list[float]
    finish: list[float]
    cost: float
    objective_value: int
    status: str
    dropped: list[int]
    wall_time_s: float

    @property
    def feasible(self) -> bool:
        return not self.dropped

    @property
    def served(self) -> int:
        return len({node for route in self.routes for node in route}) // 2


class DarpSolveError(RuntimeError):
    """The solver returned no solution (infeasible model, or a solution or time limit too tight)."""


def problem_from_instance(instance: DarpInstance) -> DarpProblem:
    """The DARP of a Cordeau instance, node ids unchanged."""
    n = instance.n_requests
    pickups = tuple(range(1, n + 1))
    return DarpProblem(
        travel=instance.distance,
        service_time=instance.service_time,
        load=instance.load,
        tw_start=instance.tw_start,
        tw_end=instance.tw_end,
        pickups=pickups,
        dropoffs=tuple(p + n for p in pickups),
        starts=(instance.start_depot,) * instance.n_vehicles,
        ends=(instance.end_depot,) * instance.n_vehicles,
        capacity=instance.capacity,
        max_ride=np.full(n, instance.max_ride_time),
        release=instance.tw_start[list(pickups)],
        max_wait=np.full(n, math.inf),
        max_route_duration=instance.max_route_duration,
    )
