"""A general dial-a-ride solver on the OR-Tools routing library: ``solve_darp`` (and ``solve_instance`` for a
Cordeau instance) searches the model of ``masp.algos.darp.routing`` for the problem of
``masp.algos.darp.problem``.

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
import math
import random
import time

import numpy as np
from ortools.constraint_solver import routing_enums_pb2

from masp.algos.darp.check import check_routes
from masp.algos.darp.instance import DarpInstance
from masp.algos.darp.problem import DarpProblem, DarpSolution, DarpSolveError, DarpSolverConfig, problem_from_instance
from masp.algos.darp.routing import Bounds, RoutingModel, search_parameters

# Each LNS step removes between these many related requests (capped by a third of the requests).
LNS_REMOVED = (3, 12)

# Shaw's determinism exponent: the i-th most related request is removed with a probability that falls
# off like a power of its rank; higher values remove more strictly the closest ones.
LNS_DETERMINISM = 4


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
    model = RoutingModel(problem, config)
    best, statuses = None, []
    strategies = config.first_solutions()[: config.restarts]
    for run, strategy in enumerate(strategies):
        share = clock.share(len(strategies) - run)
        if share is not None and share <= 0:
            break
        assignment = model.routing.SolveWithParameters(search_parameters(config, strategy, share))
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


def _ruin_and_recreate(model: RoutingModel, best: DarpSolution, clock: _Clock) -> DarpSolution:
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
        parameters = search_parameters(config, config.first_solution_strategy, clock.share())
        assignment = routing.SolveFromAssignmentWithParameters(partial, parameters)
        if assignment is not None:
            best = _better(best, model.solution(assignment, _status_name(routing.status())))
    return best


def _relatedness(problem: DarpProblem, bounds: Bounds) -> np.ndarray:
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
