"""The dial-a-ride model on the OR-Tools routing library (``RoutingModel``), and its search parameters.

The model works in scaled integers and is built so that every integer-feasible schedule is also
feasible in exact arithmetic: travel plus service times are rounded up, window and limit upper bounds
rounded down. Arc costs are rounded to the nearest unit; the reported cost is recomputed in floating
point (and, for Cordeau instances, re-checked by :func:`check_routes`).

Ride times are OR-Tools pickup-to-delivery limits on the time dimension (filtered during local
search, not only propagated), and every node window is tightened beforehand from its partner's
window, the ride limit and the depots, so that insertion heuristics see most of the ride-time
constraint through ordinary time windows.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ortools.constraint_solver import pywrapcp, routing_enums_pb2

from masp.algos.darp.problem import DarpProblem, DarpSolution, DarpSolveError, DarpSolverConfig

# Passenger-time objectives keep distance as a tie-break, this many times lighter: local search and
# guided local search work on arc costs and are nearly blind without them.
TIME_WEIGHT = 100

# OR-Tools caps the search that completes each local-search neighbour at 0.1 s of wall time by default,
# which a loaded machine can hit, rejecting the neighbour by chance. Completions here are far faster;
# this cap only keeps a pathological one from hanging the solve (and breaks determinism if hit).
NEIGHBOUR_COMPLETION_LIMIT_S = 10


def search_parameters(config: DarpSolverConfig, strategy: str, time_limit_s: float | None):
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
class Bounds:
    """Scaled integer time data: windows per node, transit (service + travel) per arc."""

    earliest: np.ndarray
    latest: np.ndarray
    transit: np.ndarray
    ride: np.ndarray  # per request: upper bound on cumul(drop-off) - cumul(pickup)


class RoutingModel:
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


def _tightened_bounds(problem: DarpProblem, scale: int, with_sink: Callable[[np.ndarray], np.ndarray]) -> Bounds:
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
    return Bounds(earliest=earliest, latest=latest, transit=transit, ride=ride)


def _impossible_arcs(problem: DarpProblem, bounds: Bounds) -> np.ndarray:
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
