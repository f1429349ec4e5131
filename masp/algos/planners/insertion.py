"""Route-based planners: shuttles follow per-shuttle stop lists, made by insertion or by a solver.

* ``InsertionDispatcher``: each new request is inserted into the route of the shuttle where it adds
  the least passenger time (cheapest insertion), and routes are followed stop by stop.
  ``ReinsertionDispatcher`` rebuilds all routes that way at every step instead.
* ``RollingHorizonPolicy``: re-plans every route with a solver whenever a request appears (the solvers:
  ``masp.algos.planners.replan``).

Like the heuristics (``masp.algos.planners.heuristics``), they read the env's world: perfect knowledge of
the present, none of the future.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from masp.algos.planners.heuristics import DROPOFF, PICKUP, PlannerBase, Stop
from masp.core import validation
from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.envs.shuttle.steering import steps_to_reach
from masp.envs.shuttle.types import UNRELEASED, WAITING, Cell, EpisodeState, Passenger, Shuttle
from masp.networks.travel import MANHATTAN, Travel


def route_cost(
    start: Cell,
    t: int,
    stops: list[Stop],
    onboard: int,
    capacity: int,
    heading: int | None = None,
    travel: Travel = MANHATTAN,
) -> float | None:
    """Total completion time (sum of drop-off ETAs) of ``stops`` from ``start`` at ``t``, or None
    if the load would exceed capacity on the way; the legs timed by ``travel``.

    A request not made yet (in a look-ahead planner's sampled future) boards from the step after it is
    made. Given the shuttle's ``heading`` (on the grid), the first leg counts the U-turn it may need.
    """
    cell, clock, load, total = start, t, onboard, 0
    if heading is not None and stops:
        clock += steps_to_reach(start, heading, stops[0].cell) - travel.time(start, stops[0].cell)
    for stop in stops:
        clock += travel.time(cell, stop.cell)
        cell = stop.cell
        if stop.kind == PICKUP:
            if stop.passenger.status == UNRELEASED:
                clock = max(clock, stop.passenger.request_time + 1)
            load += 1
            if load > capacity:
                return None
        else:
            load -= 1
            total += clock
    return total


def shuttle_cost(world: EpisodeState, shuttle: Shuttle, stops: list[Stop], capacity: int) -> float | None:
    """``route_cost`` of ``shuttle`` driving ``stops`` from now: from the place it is at or heading to (a
    vehicle mid-edge on a road network reaches it ``steps_left`` steps from now)."""
    return route_cost(
        shuttle.cell, world.t + shuttle.steps_left, stops, len(shuttle.onboard), capacity, travel=world.travel
    )


class RoutePolicy(PlannerBase):
    """Shuttles follow per-shuttle stop lists; subclasses decide how the lists are (re)made."""

    every_step = False  # plan at every step with work left, not only when a request appears

    def reset(self, env: ShuttleParallelEnv, seed: int | None = None) -> None:
        super().reset(env, seed)
        self.routes: list[list[Stop]] = [[] for _ in env.world.shuttles]
        self.known: set[int] = set()

    def targets(self) -> list[Cell | None]:
        world = self.env.world
        new = [p for p in world.waiting if p.status == WAITING and id(p) not in self.known]
        self._reconcile()
        self.known.update(id(p) for p in new)
        if new or (self.every_step and any(self.routes)):
            self.plan(new)
        return [route[0].cell if route else None for route in self.routes]

    def _reconcile(self) -> None:
        """Drop finished stops, and fix routes when a passenger boarded another shuttle than planned
        or earlier than planned (boarding is automatic: any shuttle with a free seat on the origin
        takes the passenger). A route that no longer fits the seats is rebuilt by cheapest insertion."""
        world, capacity = self.env.world, self.env.config.capacity
        for s, route in zip(world.shuttles, self.routes):
            # a stop passed, or of a passenger no longer waiting and not aboard this shuttle: aboard another,
            # or gone (an abandoned request never boarded, so its shuttle is None)
            route[:] = [
                stop
                for stop in route
                if not stop.done() and not (stop.passenger.status != WAITING and stop.passenger.shuttle != s.index)
            ]
            planned = {id(stop.passenger) for stop in route if stop.kind == DROPOFF}
            for p in s.onboard:
                if id(p) not in planned:
                    # fits nowhere: then the route without it is over the seats too, and is rebuilt below
                    route[:] = (
                        cheapest_insertion(s, world.t, route, [Stop(p, DROPOFF)], capacity, world.travel) or route
                    )
            if shuttle_cost(world, s, route, capacity) is None:
                route[:] = self._rebuilt(s, route)

    def _rebuilt(self, shuttle: Shuttle, route: list[Stop]) -> list[Stop]:
        """``route``'s stops re-inserted one by one: onboard drop-offs first, then the pickups in their
        planned order. Every trip fits: after the last drop-off of a rebuilt route a seat is free."""
        world, capacity = self.env.world, self.env.config.capacity
        rebuilt: list[Stop] = []
        for p in shuttle.onboard:
            rebuilt = cheapest_insertion(shuttle, world.t, rebuilt, [Stop(p, DROPOFF)], capacity, world.travel)
        for stop in route:
            if stop.kind == PICKUP:
                rebuilt = cheapest_insertion(
                    shuttle, world.t, rebuilt, [stop, Stop(stop.passenger, DROPOFF)], capacity, world.travel
                )
        return rebuilt

    def plan(self, new: list[Passenger]) -> None:
        raise NotImplementedError


class InsertionDispatcher(RoutePolicy):
    """Cheapest insertion: each new request goes where it adds the least total completion time."""

    name = "dispatch"

    def plan(self, new: list[Passenger]) -> None:
        insert_requests(self.routes, self.env.world, self.env.config.capacity, oldest_first(new))


def oldest_first(requests: list[Passenger]) -> list[Passenger]:
    return sorted(requests, key=lambda q: q.request_time)


def insert_requests(routes: list[list[Stop]], world: EpisodeState, capacity: int, new: list[Passenger]) -> None:
    """Put each new request, in the order given, into the route where it adds the least completion time."""
    for p in new:
        best = None
        for s, route in zip(world.shuttles, routes):
            base = shuttle_cost(world, s, route, capacity)
            trial = cheapest_insertion(s, world.t, route, [Stop(p, PICKUP), Stop(p, DROPOFF)], capacity, world.travel)
            if trial is not None and base is not None:
                cost = shuttle_cost(world, s, trial, capacity) - base
                if best is None or cost < best[0]:
                    best = (cost, s.index, trial)
        if best is not None:
            routes[best[1]] = best[2]


class ReinsertionDispatcher(RoutePolicy):
    """Cheapest insertion from scratch at every step: each shuttle's onboard drop-offs, then every
    waiting request (oldest first) into the fleet's routes. No plan is kept between steps, so the
    action depends on the present state only (a Markov expert for DAgger), and a request inserted
    early is moved when a later one makes another shuttle the better choice.

    Insertion is greedy, so the order of the requests matters. With ``orders`` > 1 the plan is also
    built newest first and in ``orders - 2`` shuffled orders (drawn from a generator seeded by the
    clock, so the action still depends on the present state only), and the fleet plan with the least
    total completion time is kept: on the 4-shuttle config, 6 orders cut W+IV by about 4%.
    """

    every_step = True

    def __init__(self, orders: int = 1) -> None:
        validation.integer("orders", orders, 1)
        self.orders = orders
        self.name = "reinsert" if orders == 1 else f"reinsert_{orders}"

    def plan(self, new: list[Passenger]) -> None:
        world = self.env.world
        waiting = oldest_first([p for p in world.waiting if p.status == WAITING])
        self.routes = insertion_plan(world, self.env.config.capacity, waiting, self.orders)


def insertion_plan(world: EpisodeState, capacity: int, requests: list[Passenger], orders: int = 1) -> list[list[Stop]]:
    """Every shuttle's route from scratch: its onboard drop-offs by cheapest insertion, then ``requests`` in
    the order given. With ``orders`` > 1 also newest first and in ``orders - 2`` shuffled orders (from a
    generator seeded by the clock, so the plan depends on the present state only), keeping the fleet plan
    with the least total completion time."""
    sequences = [requests]
    if len(requests) > 1:  # with fewer, every order is the same
        rng = np.random.default_rng(world.t)
        shuffled = ([requests[i] for i in rng.permutation(len(requests))] for _ in range(orders - 2))
        sequences = [requests, requests[::-1], *shuffled][:orders]
    drop_offs = []  # the same for every order; insert_requests replaces routes, never edits them
    for s in world.shuttles:
        route: list[Stop] = []
        for p in s.onboard:
            route = cheapest_insertion(s, world.t, route, [Stop(p, DROPOFF)], capacity, world.travel)
        drop_offs.append(route)
    best = None
    for sequence in sequences:
        routes = list(drop_offs)
        insert_requests(routes, world, capacity, sequence)
        cost = sum(shuttle_cost(world, s, r, capacity) for s, r in zip(world.shuttles, routes))
        if best is None or cost < best[0]:
            best = (cost, routes)
    return best[1]


def cheapest_insertion(
    shuttle: Shuttle, t: int, route: list[Stop], stops: list[Stop], capacity: int, travel: Travel = MANHATTAN
) -> list[Stop] | None:
    """``route`` with ``stops`` (one stop, or a pickup and its drop-off in order) inserted where the
    total completion time grows least; None if no position respects capacity."""
    best, best_cost = None, None
    n = len(route)
    pairs = (
        [(i, i) for i in range(n + 1)] if len(stops) == 1 else [(i, j) for i in range(n + 1) for j in range(i, n + 1)]
    )
    for i, j in pairs:
        if len(stops) == 1:
            trial = route[:i] + stops + route[i:]
        else:
            trial = route[:i] + [stops[0]] + route[i:j] + [stops[1]] + route[j:]
        cost = route_cost(shuttle.cell, t + shuttle.steps_left, trial, len(shuttle.onboard), capacity, travel=travel)
        if cost is not None and (best_cost is None or cost < best_cost):
            best, best_cost = trial, cost
    return best


class RollingHorizonPolicy(RoutePolicy):
    """Re-plan all routes with ``solve`` whenever a request appears (or, with ``every_step``, at
    every step with work left: the actions then depend on the present state only, which is what an
    expert that labels states someone else visited must do).

    ``solve(world, capacity) -> list[list[Stop]]`` sees the present only: shuttles, their onboard
    passengers and the waiting requests; see ``masp.algos.planners.replan`` for the exact and OR-Tools ones.
    If a solver finds no plan in its time limit, the new requests are inserted into the current
    routes instead (cheapest insertion), and ``fallbacks`` counts how often that happened.
    """

    def __init__(self, solve: Callable, name: str, every_step: bool = False) -> None:
        self.solve = solve
        self.name = name
        self.every_step = every_step
        self.fallbacks = 0

    def plan(self, new: list[Passenger]) -> None:
        from masp.algos.darp.problem import DarpSolveError

        try:
            self.routes = self.solve(self.env.world, self.env.config.capacity)
        except DarpSolveError:
            self.fallbacks += 1
            insert_requests(self.routes, self.env.world, self.env.config.capacity, oldest_first(new))
