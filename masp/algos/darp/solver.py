"""A general dial-a-ride solver on the OR-Tools routing library.

The model works in scaled integers and is built so that every integer-feasible schedule is also
feasible in exact arithmetic: travel plus service times are rounded up, window and limit upper bounds
rounded down. Arc costs are rounded to the nearest unit; the reported cost is recomputed in floating
point (and, for Cordeau instances, re-checked by :func:`check_routes`).

Ride times are OR-Tools pickup-to-delivery limits on the time dimension (filtered during local
search, not only propagated), and every node window is tightened beforehand from its partner's
window, the ride limit and the depots, so that insertion heuristics see most of the ride-time
constraint through ordinary time windows.

Search. Guided local search stalls on the larger Cordeau instances: it cycles between a few
solutions within seconds and gets no further however long it runs. The default search is therefore
a ruin-and-recreate large neighbourhood search (LNS; Shaw 1998, Ropke & Pisinger 2006) around
OR-Tools: each first solution is descended to a local optimum; then, from the best one, each step
removes a handful of related requests (close in space and time to a random seed request), hands the
partial routes back to OR-Tools as its starting solution, and lets a greedy descent tidy the ruined
routes, re-insert the removed requests (any insertion pays, since a dropped request costs more than
any route) and improve the whole until it is a local optimum again. A result at least as good as
the current solution replaces it; the loop runs for ``lns_iterations`` steps. ``lns=False`` runs the
configured metaheuristic instead, for ``solution_limit`` solutions.

Determinism. The budget counts steps, not seconds: greedy descent stops at a local optimum by itself,
the LNS runs a fixed number of steps drawn from a seeded generator, and a metaheuristic stops after a
fixed number of solutions, so identical calls give identical routes and schedules on any machine. A
time limit would cut the search wherever the clock happens to be, and among the many tours of equal
cost (common on the grid) the one returned would change from run to run. ``time_limit_s`` remains as
an optional safety net; when it binds, the result depends on machine speed and load.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ortools.constraint_solver import pywrapcp, routing_enums_pb2

from masp.algos.darp.check import check_routes
from masp.algos.darp.instance import DarpInstance
from masp.core import validation

OBJECTIVES = ("distance", "service_time", "makespan")
# Passenger-time objectives keep distance as a tie-break, this many times lighter: local search and
# guided local search work on arc costs and are nearly blind without them.
TIME_WEIGHT = 100
# Restarts begin from these first solutions in turn (after the configured one): guided local search
# stalls on DARP after a while, and a fresh start from a different construction pays off more.
FIRST_SOLUTION_PORTFOLIO = ("PARALLEL_CHEAPEST_INSERTION", "LOCAL_CHEAPEST_COST_INSERTION", "LOCAL_CHEAPEST_INSERTION")
# Each LNS step removes between these many related requests (capped by a third of the requests).
LNS_REMOVED = (3, 12)
# Shaw's determinism exponent: the i-th most related request is removed with a probability that falls
# off like a power of its rank; higher values remove more strictly the closest ones.
LNS_DETERMINISM = 4
# OR-Tools caps the search that completes each local-search neighbour at 0.1 s of wall time by default,
# which a loaded machine can hit, rejecting the neighbour by chance. Completions here are far faster;
# this cap only keeps a pathological one from hanging the solve (and breaks determinism if hit).
NEIGHBOUR_COMPLETION_LIMIT_S = 10
# Metaheuristics that end by themselves; the others search until a solution or time limit.
SELF_ENDING_METAHEURISTICS = ("GREEDY_DESCENT",)


@dataclass(frozen=True)
class DarpSolverConfig:
    first_solution_strategy: str = "PARALLEL_CHEAPEST_INSERTION"
    local_search_metaheuristic: str = "GUIDED_LOCAL_SEARCH"
    # Ruin-and-recreate steps after the first local optimum: the search budget (see the module docstring).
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
    # Ruin-and-recreate after the first local optimum (see the module docstring); the first solutions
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


def solve_instance(instance: DarpInstance, config: DarpSolverConfig | None = None) -> DarpSolution:
    """Solve a Cordeau instance; a served solution's cost is re-checked by :func:`check_routes`."""
    solution = solve_darp(problem_from_instance(instance), config)
    if solution.feasible:
        checked = check_routes(instance, solution.routes)
        if abs(checked - solution.cost) > 1e-6:
            raise AssertionError(f"{instance.name}: solver cost {solution.cost} != checked cost {checked}")
    return solution


def solve_darp(problem: DarpProblem, config: DarpSolverConfig | None = None) -> DarpSolution:
    """Solve ``problem``; raise DarpSolveError if OR-Tools finds no solution at all."""
    config = config or DarpSolverConfig()
    if config.objective == "makespan" and math.isfinite(problem.max_route_duration):
        # The global span counts from the earliest departure; with late departures allowed, it is the
        # makespan only if starts are pinned, which would change what a route-duration limit means.
        raise ValueError("the makespan objective does not support a route-duration limit")
    if not problem.n_requests:  # a valid demand (an episode with no requests): every vehicle stays at its start
        return _solution_without_requests(problem)
    clock = _Clock(config.time_limit_s)
    model = _RoutingModel(problem, config)
    best, statuses = None, []
    strategies = config.first_solutions()[: config.restarts]
    for run, strategy in enumerate(strategies):
        share = clock.share(len(strategies) - run)
        if share is not None and share <= 0:
            break
        assignment = model.routing.SolveWithParameters(_search_parameters(config, strategy, share))
        statuses.append(model.routing.status())
        if assignment is not None:
            best = _better(best, model.solution(assignment, _status_name(statuses[-1])))
    if best is None:
        if routing_enums_pb2.RoutingSearchStatus.ROUTING_INFEASIBLE in statuses:
            raise DarpSolveError("infeasible: OR-Tools proved the model has no solution")
        names = ", ".join(_status_name(s) for s in statuses)
        raise DarpSolveError(f"no solution found{clock.describe()} (routing status {names})")
    if config.lns and problem.n_requests:
        best = _ruin_and_recreate(model, best, clock)
    return dataclasses.replace(best, wall_time_s=clock.elapsed())


def _solution_without_requests(problem: DarpProblem) -> DarpSolution:
    """The optimum of a problem with no requests: empty routes, nothing driven, nothing to wait for."""
    departures = [float(problem.tw_start[start]) for start in problem.starts]
    return DarpSolution(
        routes=[[] for _ in problem.starts],
        begin={},
        departure=departures,
        finish=list(departures),
        cost=0.0,
        objective_value=0,
        status="no requests",
        dropped=[],
        wall_time_s=0.0,
    )


class _Clock:
    """The optional wall-clock safety net: the time left to share out, or None for no limit."""

    def __init__(self, limit_s: float | None) -> None:
        self.limit_s, self.started = limit_s, time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def share(self, parts: int = 1) -> float | None:
        """An equal part of the time left, or None without a time limit."""
        return None if self.limit_s is None else (self.limit_s - self.elapsed()) / parts

    def expired(self) -> bool:
        return self.limit_s is not None and self.elapsed() >= self.limit_s - 1e-3

    def describe(self) -> str:
        return "" if self.limit_s is None else f" within {self.limit_s:g} s"


def _better(best: DarpSolution | None, candidate: DarpSolution) -> DarpSolution:
    """The better of two solutions: fewer dropped requests first, then the lower objective; ties go
    to the candidate, so that LNS may move across plateaus."""
    if best is None or (len(candidate.dropped), candidate.objective_value) <= (len(best.dropped), best.objective_value):
        return candidate
    return best


def _status_name(status: int) -> str:
    return routing_enums_pb2.RoutingSearchStatus.Value.Name(status)


def _ruin_and_recreate(model: _RoutingModel, best: DarpSolution, clock: _Clock) -> DarpSolution:
    """Improve ``best`` by removing and re-inserting related requests, ``lns_iterations`` times (fewer if
    the safety-net time limit runs out)."""
    problem, routing, config = model.problem, model.routing, model.config
    request_of = {
        node: r for r, pair in enumerate(zip(problem.pickups, problem.dropoffs, strict=True)) for node in pair
    }
    related = _relatedness(problem, model.bounds)
    fewest, most = min(LNS_REMOVED[0], problem.n_requests), LNS_REMOVED[1]
    most = max(fewest, min(most, problem.n_requests // 3))
    rng = random.Random(config.seed)
    # Search parameters other than limits and the metaheuristic are fixed when the first search
    # closes the model, so each step uses the same operators as the first searches.
    for _ in range(config.lns_iterations):
        if clock.expired():
            break
        removed = _related_requests(related, rng.randint(fewest, most), rng)
        kept = [
            [model.manager.NodeToIndex(node) for node in route if request_of[node] not in removed]
            for route in best.routes
        ]
        # Only the routes, not ReadAssignmentFromRoutes: that completes the other variables with a CP search
        # bounded by nothing but the time limit, which took up to 12 s on a six-request makespan problem.
        partial = routing.solver().Assignment()
        if not routing.RoutesToAssignment(kept, True, True, partial):
            raise AssertionError(f"OR-Tools rejected routes taken from its own solution: {kept}")
        parameters = _search_parameters(config, config.first_solution_strategy, clock.share())
        assignment = routing.SolveFromAssignmentWithParameters(partial, parameters)
        if assignment is not None:
            best = _better(best, model.solution(assignment, _status_name(routing.status())))
    return best


def _relatedness(problem: DarpProblem, bounds: _Bounds) -> np.ndarray:
    """Shaw's relatedness of request pairs (lower: more related): the transit times between their
    pickups and between their drop-offs, plus how far apart their windows open and close."""
    pickups, dropoffs = np.array(problem.pickups), np.array(problem.dropoffs)
    transit, earliest, latest = bounds.transit, bounds.earliest, bounds.latest
    return (
        transit[np.ix_(pickups, pickups)]
        + transit[np.ix_(dropoffs, dropoffs)]
        + np.abs(earliest[pickups][:, None] - earliest[pickups][None, :])
        + np.abs(latest[dropoffs][:, None] - latest[dropoffs][None, :])
    )


def _related_requests(related: np.ndarray, count: int, rng: random.Random) -> set[int]:
    """A random seed request and ``count - 1`` others drawn with a bias towards the most related."""
    seed = rng.randrange(len(related))
    others = [int(r) for r in np.argsort(related[seed], kind="stable") if r != seed]
    removed = {seed}
    while len(removed) < count:
        removed.add(others.pop(math.floor(len(others) * rng.random() ** LNS_DETERMINISM)))
    return removed


def _search_parameters(config: DarpSolverConfig, strategy: str, time_limit_s: float | None):
    """One OR-Tools search; ``time_limit_s`` None leaves it unlimited in time."""
    parameters = pywrapcp.DefaultRoutingSearchParameters()
    parameters.first_solution_strategy = getattr(routing_enums_pb2.FirstSolutionStrategy, strategy)
    metaheuristic = "GREEDY_DESCENT" if config.lns else config.local_search_metaheuristic
    parameters.local_search_metaheuristic = getattr(routing_enums_pb2.LocalSearchMetaheuristic, metaheuristic)
    if time_limit_s is not None:
        parameters.time_limit.FromMilliseconds(max(1, round(time_limit_s * 1000)))
    parameters.lns_time_limit.FromSeconds(NEIGHBOUR_COMPLETION_LIMIT_S)
    if config.solution_limit is not None:
        parameters.solution_limit = config.solution_limit
    parameters.log_search = config.log_search
    return parameters


@dataclass
class _Bounds:
    """Scaled integer time data: windows per node, transit (service + travel) per arc."""

    earliest: np.ndarray
    latest: np.ndarray
    transit: np.ndarray
    ride: np.ndarray  # per request: upper bound on cumul(drop-off) - cumul(pickup)


class _RoutingModel:
    """The OR-Tools model of one DarpProblem and the translation of its assignments."""

    def __init__(self, problem: DarpProblem, config: DarpSolverConfig) -> None:
        self.problem, self.config = problem, config
        self.n_nodes = len(problem.travel)
        # Open routes end at a sink node reached at no cost from anywhere.
        self.sink = self.n_nodes if problem.ends is None else None
        ends = [self.sink] * problem.n_vehicles if problem.ends is None else list(problem.ends)
        size = self.n_nodes + (self.sink is not None)
        self.manager = pywrapcp.RoutingIndexManager(size, problem.n_vehicles, list(problem.starts), ends)
        self.routing = pywrapcp.RoutingModel(self.manager)
        self.bounds = _tightened_bounds(problem, config.scale, self._with_sink)
        self.impossible = _impossible_arcs(problem, self.bounds)
        self._add_distance_cost()
        self._remove_impossible_arcs()
        self._add_capacity()
        self._add_time()
        self._add_requests()

    def _with_sink(self, matrix: np.ndarray) -> np.ndarray:
        """Append the sink row and column (zero cost into the sink) for open routes."""
        if self.sink is None:
            return matrix
        padded = np.zeros((self.n_nodes + 1, self.n_nodes + 1), dtype=matrix.dtype)
        padded[: self.n_nodes, : self.n_nodes] = matrix
        return padded

    def _add_distance_cost(self) -> None:
        cost = self._with_sink(np.rint(self.problem.travel * self.config.scale).astype(np.int64))
        self.max_arc = int(cost.max())
        # Impossible arcs never appear in a solution; pricing them out of reach keeps them off the
        # neighbour lists that local search operators explore.
        cost[self.impossible] = 100 * (self.max_arc + 1)
        self.routing.SetArcCostEvaluatorOfAllVehicles(self.routing.RegisterTransitMatrix(cost.tolist()))

    def _remove_impossible_arcs(self) -> None:
        ends = {self.routing.End(v) for v in range(self.problem.n_vehicles)}
        starts = {self.routing.Start(v) for v in range(self.problem.n_vehicles)}
        for u, row in enumerate(self.impossible):
            banned = [j for v in np.flatnonzero(row) for j in self._indices(int(v)) if j not in starts]
            for i in self._indices(u):
                if i not in ends and banned:
                    self.routing.NextVar(i).RemoveValues(banned)

    def _add_capacity(self) -> None:
        load = np.append(self.problem.load, 0) if self.sink is not None else self.problem.load
        demand = self.routing.RegisterUnaryTransitVector([int(q) for q in load])
        self.routing.AddDimensionWithVehicleCapacity(
            demand, 0, [self.problem.capacity] * self.problem.n_vehicles, True, "load"
        )

    def _add_time(self) -> None:
        bounds, problem = self.bounds, self.problem
        horizon = int(bounds.latest.max())
        transit = self.routing.RegisterTransitMatrix(bounds.transit.tolist())
        # Waiting is slack; starts are not pinned to zero because vehicles may leave late.
        self.routing.AddDimension(transit, horizon, horizon, False, "time")
        self.time = self.routing.GetDimensionOrDie("time")
        for node in range(len(bounds.earliest)):
            for index in self._indices(node):
                self.time.CumulVar(index).SetRange(int(bounds.earliest[node]), int(bounds.latest[node]))
        if math.isfinite(problem.max_route_duration):
            limit = math.floor(problem.max_route_duration * self.config.scale)
            for vehicle in range(problem.n_vehicles):
                start, end = self.routing.Start(vehicle), self.routing.End(vehicle)
                # Skipped when the depot windows already imply it: a span limit makes OR-Tools
                # filter moves with a linear program, which slows local search down.
                if self.time.CumulVar(end).Max() - self.time.CumulVar(start).Min() > limit:
                    self.time.SetSpanUpperBoundForVehicle(limit, vehicle)
        if self.config.objective == "makespan":
            # Pinning the departures makes the global span (latest end - earliest start) the makespan;
            # waiting at the start is still possible as slack.
            for vehicle in range(problem.n_vehicles):
                start = self.time.CumulVar(self.routing.Start(vehicle))
                start.SetMax(start.Min())
            self.time.SetGlobalSpanCostCoefficient(TIME_WEIGHT)

    def _indices(self, node: int) -> list[int]:
        """Routing indices of a node: a depot shared by several vehicles has one index per vehicle."""
        problem = self.problem
        indices = [self.routing.Start(v) for v in range(problem.n_vehicles) if problem.starts[v] == node]
        if problem.ends is not None:
            indices += [self.routing.End(v) for v in range(problem.n_vehicles) if problem.ends[v] == node]
        elif node == self.sink:
            indices += [self.routing.End(v) for v in range(problem.n_vehicles)]
        return indices or [self.manager.NodeToIndex(node)]

    def _add_requests(self) -> None:
        problem, solver = self.problem, self.routing.solver()
        # Dropping a request costs more than any complete solution, so drops only ever mean the
        # search found no way to insert it; they are reported, never hidden.
        time_terms = {"distance": 0, "service_time": problem.n_requests, "makespan": 1}[self.config.objective]
        penalty = (
            1
            + (self.n_nodes + problem.n_vehicles) * self.max_arc
            + (time_terms * TIME_WEIGHT * int(self.bounds.latest.max()))
        )
        for pair, (pickup, dropoff) in enumerate(zip(problem.pickups, problem.dropoffs, strict=True)):
            p, d = self.manager.NodeToIndex(pickup), self.manager.NodeToIndex(dropoff)
            self.routing.AddPickupAndDelivery(p, d)
            solver.Add(self.routing.VehicleVar(p) == self.routing.VehicleVar(d))
            if problem.vehicle is not None and problem.vehicle[pair] is not None:
                # SetAllowedVehiclesForIndex takes an absl::Span the 9.15 Python binding cannot build;
                # restricting the vehicle variable is the same constraint (-1: dropped, as above).
                self.routing.VehicleVar(p).SetValues([-1, problem.vehicle[pair]])
            solver.Add(self.time.CumulVar(p) <= self.time.CumulVar(d))
            self.routing.AddDisjunction([p], penalty)
            self.routing.AddDisjunction([d], penalty)
            limit = int(self.bounds.ride[pair])
            if limit < int(self.bounds.latest.max()):
                # The pickup-to-delivery limit lets local search filter moves cheaply; it is not a
                # constraint of the CP model, so the ride limit is also posted on the cumuls.
                self.time.SetPickupToDeliveryLimitFunctionForPair(lambda _p, _d, limit=limit: limit, pair)
                solver.Add(self.time.CumulVar(d) - self.time.CumulVar(p) <= limit)
            if self.config.objective == "service_time":
                release = math.ceil(problem.release[pair] * self.config.scale)
                self.time.SetCumulVarSoftUpperBound(d, release, TIME_WEIGHT)

    def solution(self, assignment: pywrapcp.Assignment, search_status: str) -> DarpSolution:
        """Routes and schedule of ``assignment``; the caller fills in the wall time."""
        problem, routing, scale = self.problem, self.routing, self.config.scale
        routes, begin, departure, finish = [], {}, [], []
        for vehicle in range(problem.n_vehicles):
            index = assignment.Value(routing.NextVar(routing.Start(vehicle)))
            departure.append(assignment.Value(self.time.CumulVar(routing.Start(vehicle))) / scale)
            route = []
            while not routing.IsEnd(index):
                node = self.manager.IndexToNode(index)
                route.append(node)
                begin[node] = assignment.Value(self.time.CumulVar(index)) / scale
                index = assignment.Value(routing.NextVar(index))
            finish.append(assignment.Value(self.time.CumulVar(routing.End(vehicle))) / scale)
            routes.append(route)
        visited = {node for route in routes for node in route}
        dropped = [r for r, pickup in enumerate(problem.pickups) if pickup not in visited]
        status = search_status if not dropped else f"dropped {len(dropped)} request(s): {dropped}"
        return DarpSolution(
            routes=routes,
            begin=begin,
            departure=departure,
            finish=finish,
            cost=self._route_distance(routes),
            objective_value=assignment.ObjectiveValue(),
            status=status,
            dropped=dropped,
            wall_time_s=0.0,
        )

    def _route_distance(self, routes: list[list[int]]) -> float:
        travel, total = self.problem.travel, 0.0
        for vehicle, route in enumerate(routes):
            if not route:
                continue
            path = [self.problem.starts[vehicle], *route]
            if self.problem.ends is not None:
                path.append(self.problem.ends[vehicle])
            total += float(sum(travel[u, v] for u, v in itertools.pairwise(path)))
        return total


def _tightened_bounds(problem: DarpProblem, scale: int, with_sink: Callable[[np.ndarray], np.ndarray]) -> _Bounds:
    """Scaled windows, narrowed by what the ride limits and the depots imply.

    All bounds are derived from the integer model itself, so they only remove values no
    integer-feasible schedule can take.
    """
    service = np.ceil(problem.service_time * scale).astype(np.int64)
    transit = with_sink(np.ceil((problem.service_time[:, None] + problem.travel) * scale).astype(np.int64))
    earliest = np.ceil(problem.tw_start * scale).astype(np.int64)
    latest = np.floor(np.where(np.isfinite(problem.tw_end), problem.tw_end, _horizon(problem)) * scale)
    latest = latest.astype(np.int64)
    if len(transit) > len(earliest):  # the open-route sink: reached once the last service ends
        transit[:-1, -1] = service
        earliest, latest = np.append(earliest, 0), np.append(latest, latest.max())
    ride = _scaled_limit(problem.max_ride + problem.service_time[list(problem.pickups)], scale, latest.max())
    wait = _scaled_limit(problem.release + problem.max_wait, scale, latest.max())
    pickups, dropoffs = np.array(problem.pickups), np.array(problem.dropoffs)
    earliest[pickups] = np.maximum(earliest[pickups], np.ceil(problem.release * scale).astype(np.int64))
    latest[pickups] = np.minimum(latest[pickups], wait)
    starts = list(problem.starts)
    ends = list(problem.ends) if problem.ends is not None else None
    for _ in range(2):  # a second pass picks up the bounds the first one enabled
        # Reachable from some vehicle start / able to reach some vehicle end in time.
        reach = np.min(earliest[starts][:, None] + transit[starts, :], axis=0)
        earliest = np.maximum(earliest, np.where(np.isin(np.arange(len(earliest)), starts), earliest, reach))
        if ends is not None:
            back = np.max(latest[ends][None, :] - transit[:, ends], axis=1)
            latest = np.minimum(latest, np.where(np.isin(np.arange(len(latest)), ends), latest, back))
        direct = transit[pickups, dropoffs]
        earliest[dropoffs] = np.maximum(earliest[dropoffs], earliest[pickups] + direct)
        earliest[pickups] = np.maximum(earliest[pickups], earliest[dropoffs] - ride)
        latest[pickups] = np.minimum(latest[pickups], latest[dropoffs] - direct)
        latest[dropoffs] = np.minimum(latest[dropoffs], latest[pickups] + ride)
    if np.any(earliest > latest):
        raise DarpSolveError(f"infeasible: empty time window at node(s) {np.flatnonzero(earliest > latest).tolist()}")
    return _Bounds(earliest=earliest, latest=latest, transit=transit, ride=ride)


def _impossible_arcs(problem: DarpProblem, bounds: _Bounds) -> np.ndarray:
    """Arcs u -> v no feasible route can use (Cordeau 2006 style arc elimination).

    u -> v is impossible if v's window closes before the vehicle can get there from u, or if it
    lies between a pickup and its drop-off on a detour longer than the ride limit.
    """
    transit, earliest, latest = bounds.transit, bounds.earliest, bounds.latest
    shortest = _shortest_transits(transit)
    impossible = earliest[:, None] + transit > latest[None, :]
    pickups, dropoffs = np.array(problem.pickups), np.array(problem.dropoffs)
    for p, d, ride in zip(pickups, dropoffs, bounds.ride, strict=True):
        after_pickup = transit[p, :] + shortest[:, d] > ride
        before_dropoff = shortest[p, :] + transit[:, d] > ride
        after_pickup[d] = before_dropoff[p] = False
        impossible[p, after_pickup] = True
        impossible[before_dropoff, d] = True
        impossible[d, p] = True
    return impossible


def _shortest_transits(transit: np.ndarray) -> np.ndarray:
    """All-pairs shortest transit times (Floyd-Warshall), so detour bounds hold for any matrix."""
    shortest = transit.copy()
    for k in range(len(shortest)):
        np.minimum(shortest, shortest[:, k : k + 1] + shortest[k : k + 1, :], out=shortest)
    return shortest


def _scaled_limit(values: np.ndarray, scale: int, cap: int) -> np.ndarray:
    """floor(values * scale), with infinity (no limit) mapped to ``cap``."""
    values = np.asarray(values, dtype=float)
    return np.where(np.isfinite(values), np.floor(np.where(np.isfinite(values), values, 0) * scale), cap).astype(
        np.int64
    )


def _horizon(problem: DarpProblem) -> float:
    """Upper bound for unbounded windows: the earliest schedule of any route fits below it.

    The earliest schedule of a route starts no later than the latest opening time and then spends at
    most one longest transit per arc.
    """
    longest = float(problem.travel.max() + problem.service_time.max())
    opening = max(float(np.max(problem.tw_start)), float(np.max(problem.release, initial=0)))
    return opening + (2 * problem.n_requests + 2) * longest
