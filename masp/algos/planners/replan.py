"""Re-planners for the rolling-horizon and look-ahead policies: the present state of the world in, routes out.

Each call sees what has happened: every shuttle's cell, its onboard passengers and the waiting requests,
plus, for a look-ahead planner, one sampled future (requests not made yet, ``demand.sample_future``),
which can board from the step after they are made. An onboard passenger becomes a request that starts
at its shuttle's cell right now and must be "picked up" at once (``max_wait=0``), so the solvers need
no notion of a half-served request. Routes minimise the total remaining passenger time from now on, the
legs timed by the world's ``travel``. On a road network a vehicle mid-edge is planned from the node it is
heading to as if it were there now (its steps left on the edge, at most one edge, are not counted).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from masp.algos.darp.requests import GridRequest
from masp.algos.planners.heuristics import DROPOFF, PICKUP, Stop
from masp.algos.planners.insertion import insertion_plan, oldest_first
from masp.core import validation
from masp.envs.shuttle.types import WAITING, EpisodeState, Passenger

# (world, capacity, future) -> one stop list per shuttle; ``future`` is optional (default: none)
Replanner = Callable[..., list[list[Stop]]]
# Ruin-and-recreate steps per OR-Tools re-plan: about the 0.5 s a re-plan used to get on a paper-size
# demand, as a step count so that re-plans are reproducible.
REPLAN_LNS_ITERATIONS = 20


def _present(
    world: EpisodeState, future: Sequence[Passenger] = ()
) -> tuple[list[Passenger], list[GridRequest], list[int | None]]:
    """Passengers still to serve (and the ``future`` ones), as solver requests relative to now, with the
    shuttle each rides."""
    passengers, requests, carrier = [], [], []
    for s in world.shuttles:
        for p in s.onboard:
            passengers.append(p)
            requests.append(GridRequest(s.cell, p.destination, 0, max_wait=0, vehicle=s.index))
            carrier.append(s.index)
    for p in world.waiting:
        if p.status == WAITING:
            passengers.append(p)
            requests.append(GridRequest(p.origin, p.destination, 0))
            carrier.append(None)
    for p in future:
        passengers.append(p)
        requests.append(GridRequest(p.origin, p.destination, p.request_time + 1 - world.t))
        carrier.append(None)
    return passengers, requests, carrier


def _stops(passengers: list[Passenger], carrier: list[int | None], sequence) -> list[Stop]:
    return [
        Stop(passengers[i], PICKUP if kind == "pickup" else DROPOFF)
        for i, kind in sequence
        if not (kind == "pickup" and carrier[i] is not None)
    ]


def exact_replanner() -> Replanner:
    """Optimal single-shuttle re-planning with the exact label-setting solver (small instances). A
    sampled future is cut to its earliest requests where the whole would exceed the solver's limit."""
    from masp.algos.darp.exact import MAX_REQUESTS, solve_exact

    def solve(world: EpisodeState, capacity: int, future: Sequence[Passenger] = ()) -> list[list[Stop]]:
        if len(world.shuttles) != 1:
            raise ValueError("rolling_exact plans for one shuttle; use rolling_ortools for a fleet")
        passengers, requests, carrier = _present(world, future)
        keep = max(MAX_REQUESTS, len(requests) - len(future))  # the present in full: too many is an error
        passengers, requests, carrier = passengers[:keep], requests[:keep], carrier[:keep]
        if not requests:
            return [[]]
        solution = solve_exact(
            requests, world.shuttles[0].cell, capacity, objective="service_time", travel=world.travel
        )
        return [_stops(passengers, carrier, solution.sequence)]

    return solve


def ortools_replanner(
    lns_iterations: int = REPLAN_LNS_ITERATIONS, time_limit_s: float | None = None, solution_limit: int | None = None
) -> Replanner:
    """Fleet re-planning with the OR-Tools DARP model (open routes, total service time).

    ``lns_iterations`` and ``solution_limit`` (solutions per OR-Tools search, which bounds each search on
    a large fleet) are each re-plan's search budget, so the same world always gets the same routes;
    ``time_limit_s`` optionally caps each re-plan's wall time, and where it binds the routes depend on
    machine speed and load.
    """
    from masp.algos.darp.grid import solve_grid_darp
    from masp.algos.darp.problem import DarpSolverConfig

    config = DarpSolverConfig(
        lns_iterations=lns_iterations, solution_limit=solution_limit, time_limit_s=time_limit_s, scale=1
    )

    def solve(world: EpisodeState, capacity: int, future: Sequence[Passenger] = ()) -> list[list[Stop]]:
        passengers, requests, carrier = _present(world, future)
        if not requests:
            return [[] for _ in world.shuttles]
        solution = solve_grid_darp(
            requests,
            [s.cell for s in world.shuttles],
            capacity,
            objective="service_time",
            open_routes=True,
            config=config,
            travel=world.travel,
        )
        return [_stops(passengers, carrier, sequence) for sequence in solution.sequences]

    return solve


def insertion_replanner(orders: int = 1) -> Replanner:
    """Cheapest insertion from scratch, any fleet: each shuttle's onboard drop-offs, then the waiting
    requests and the future ones by request time, best of ``orders`` insertion orders (as the
    ``reinsert`` planners do for the present)."""
    validation.integer("orders", orders, 1)

    def solve(world: EpisodeState, capacity: int, future: Sequence[Passenger] = ()) -> list[list[Stop]]:
        waiting = [p for p in world.waiting if p.status == WAITING]
        return insertion_plan(world, capacity, oldest_first(waiting) + list(future), orders)

    return solve
