"""Route-based planners: shuttles follow per-shuttle stop lists, made by insertion or by a solver.

* ``InsertionDispatcher``: each new request is inserted into the route of the shuttle where it adds
  the least passenger time (cheapest insertion), and routes are followed stop by stop.
  ``ReinsertionDispatcher`` rebuilds all routes that way at every step instead. ``KnnInsertionDispatcher``
  (``insertion_knn``) tries each request in the routes of its ``k`` nearest vehicles only, under time windows
  (``Windows``): what keeps it fast at city scale.
* ``RollingHorizonPolicy``: re-plans every route with a solver whenever a request appears (the solvers:
  ``masp.algos.planners.replan``).

Like the heuristics (``masp.algos.planners.heuristics``), they read the env's world: perfect knowledge of
the present, none of the future.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from masp.algos.planners.heuristics import DROPOFF, PICKUP, PlannerBase, Stop
from masp.core import validation
from masp.envs.shuttle.config import MAX_SHUTTLES, MAX_STEPS
from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.envs.shuttle.steering import steps_to_reach
from masp.envs.shuttle.types import UNRELEASED, WAITING, Cell, EpisodeState, Passenger, Shuttle
from masp.networks.travel import MANHATTAN, Travel


@dataclass(frozen=True)
class Windows:
    """Time windows on a route's stops (Alonso-Mora et al. 2017): each pickup by ``request_time + max_wait``, each
    drop-off by ``request_time +`` the direct trip time ``+ max_delay`` (None: that bound is off).

    The past can make a stop late before any insertion: a passenger boards a vehicle that did not plan for it
    (boarding is automatic) and its drop-off, or the route's other stops, can no longer keep their bounds. Such a
    route would refuse every insertion. So a stop already planned past its bound keeps its planned step as its
    bound instead (``late``, made by ``relaxed``): an insertion may not make it later still, and the new
    request's stops keep their bounds in full."""

    max_wait: int | None = None
    max_delay: int | None = None
    late: Mapping[tuple[int, str], int] = field(default_factory=dict)  # (id(passenger), kind) -> planned step
    # request id -> its direct trip time, shared by the relaxed copies (a drop-off's bound is read per trial)
    direct: dict[int, int] = field(default_factory=dict, compare=False, repr=False)

    def limit(self, stop: Stop, travel: Travel) -> int | None:
        """The last step ``stop`` may be made at, or None where no bound applies."""
        p = stop.passenger
        if stop.kind == PICKUP:
            bound = None if self.max_wait is None else p.request_time + self.max_wait
        elif self.max_delay is None:
            bound = None
        else:
            trip = self.direct.get(id(p))
            if trip is None:
                trip = self.direct[id(p)] = travel.time(p.origin, p.destination)
            bound = p.request_time + trip + self.max_delay
        late = self.late.get((id(p), stop.kind)) if self.late else None
        return bound if late is None else max(bound, late)

    def relaxed(self, stops: list[Stop], times: list[int], travel: Travel) -> Windows:
        """These windows with each of ``stops`` planned (at ``times``) past its bound bounded by its planned step."""
        late = {}
        for stop, clock in zip(stops, times):
            bound = self.limit(stop, travel)
            if bound is not None and clock > bound:
                late[(id(stop.passenger), stop.kind)] = clock
        return replace(self, late=late) if late else self


def route_cost(
    start: Cell,
    t: int,
    stops: list[Stop],
    onboard: int,
    capacity: int,
    heading: int | None = None,
    travel: Travel = MANHATTAN,
    windows: Windows | None = None,
    times: list[int] | None = None,
) -> float | None:
    """Total completion time (sum of drop-off ETAs) of ``stops`` from ``start`` at ``t``, or None
    if the load would exceed capacity on the way, or a stop would miss its bound in ``windows``; the legs
    timed by ``travel``. ``times``, if given, receives the step each stop is made at.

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
        if windows is not None:
            bound = windows.limit(stop, travel)
            if bound is not None and clock > bound:
                return None
        if times is not None:
            times.append(clock)
    return total


def shuttle_cost(
    world: EpisodeState,
    shuttle: Shuttle,
    stops: list[Stop],
    capacity: int,
    windows: Windows | None = None,
    times: list[int] | None = None,
) -> float | None:
    """``route_cost`` of ``shuttle`` driving ``stops`` from now: from the place it is at or heading to (a
    vehicle mid-edge on a road network reaches it ``steps_left`` steps from now)."""
    t = world.t + shuttle.steps_left
    return route_cost(shuttle.cell, t, stops, len(shuttle.onboard), capacity, None, world.travel, windows, times)


def route_base(
    world: EpisodeState, shuttle: Shuttle, route: list[Stop], capacity: int, windows: Windows | None
) -> tuple[float, Windows | None] | None:
    """``route``'s cost, and ``windows`` relaxed for its stops already late (``Windows``); None if it is over
    the seats."""
    times = None if windows is None else []
    base = shuttle_cost(world, shuttle, route, capacity, times=times)
    if base is None:
        return None
    return base, None if windows is None else windows.relaxed(route, times, world.travel)


def added_cost(
    world: EpisodeState,
    shuttle: Shuttle,
    route: list[Stop],
    base: float,
    p: Passenger,
    capacity: int,
    windows: Windows | None,
) -> tuple[float, list[Stop]] | None:
    """The completion time request ``p`` adds to ``route`` (of cost ``base``) inserted cheapest, and the route;
    None if it fits nowhere within the seats and ``windows``."""
    fit = _cheapest(shuttle, world.t, route, [Stop(p, PICKUP), Stop(p, DROPOFF)], capacity, world.travel, windows)
    if fit is None:
        return None
    trial, cost = fit
    return cost - base, trial


def nearest_vehicles(world: EpisodeState, place: Cell, k: int) -> list[int]:
    """The indices, in index order, of the ``k`` vehicles that reach ``place`` soonest from where each is or
    will be next (its cell, ``steps_left`` steps from now); ties to the lower index."""
    shuttles = world.shuttles
    if k >= len(shuttles):
        return list(range(len(shuttles)))
    time = world.travel.time
    etas = sorted((s.steps_left + time(s.cell, place), s.index) for s in shuttles)
    return sorted(index for _, index in etas[:k])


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


DEFAULT = "default"  # a window option's default: max_wait the env config's, max_delay twice max_wait


def check_window_options(max_wait: int | str | None, max_delay: int | str | None) -> None:
    """Each of ``max_wait`` and ``max_delay``: ``DEFAULT``, None or a number of steps (one-line errors)."""
    for name, value in (("max_wait", max_wait), ("max_delay", max_delay)):
        if value != DEFAULT:
            validation.integer(name, value, 0, MAX_STEPS, optional=True)


def env_windows(env: ShuttleParallelEnv, max_wait: int | str | None, max_delay: int | str | None) -> Windows | None:
    """The windows of the options, their defaults read from ``env``'s config; None where both are off."""
    if max_wait == DEFAULT:
        max_wait = env.config.max_wait
    if max_delay == DEFAULT:
        max_delay = None if max_wait is None else 2 * max_wait
    return None if max_wait is None and max_delay is None else Windows(max_wait, max_delay)


def oldest_first(requests: list[Passenger]) -> list[Passenger]:
    return sorted(requests, key=lambda q: q.request_time)


class InsertionDispatcher(RoutePolicy):
    """Cheapest insertion: each new request goes where it adds the least total completion time."""

    name = "dispatch"
    windows: Windows | None = None  # no time windows: every request is inserted somewhere

    def candidates(self, p: Passenger) -> list[int] | None:
        """The vehicles ``p`` is tried in (None: all)."""
        return None

    def plan(self, new: list[Passenger]) -> None:
        world, capacity = self.env.world, self.env.config.capacity
        insert_requests(self.routes, world, capacity, oldest_first(new), self.windows, self.candidates)


class KnnInsertionDispatcher(InsertionDispatcher):
    """``dispatch`` with candidate pruning and time windows: a new request is tried in the routes of the ``k``
    vehicles that reach its origin soonest (``nearest_vehicles``) only, and only where every stop keeps its
    window (``Windows``: pickup within ``max_wait`` of the request, drop-off within the direct trip time plus
    ``max_delay``); a request that fits no candidate is left unassigned (the env lets it go at its own
    ``max_wait``, or a vehicle passing its origin with a free seat takes it). ``max_wait`` defaults to the env
    config's (None: no bound), ``max_delay`` to twice ``max_wait`` (None where that is None). With ``k`` at
    least the fleet and no window binding, it makes ``dispatch``'s choices exactly."""

    name = "insertion_knn"

    def __init__(self, k: int = 8, max_wait: int | str | None = DEFAULT, max_delay: int | str | None = DEFAULT):
        validation.integer("k", k, 1, MAX_SHUTTLES)
        check_window_options(max_wait, max_delay)
        self.k, self.max_wait, self.max_delay = k, max_wait, max_delay

    def reset(self, env: ShuttleParallelEnv, seed: int | None = None) -> None:
        super().reset(env, seed)
        self.windows = env_windows(env, self.max_wait, self.max_delay)

    def candidates(self, p: Passenger) -> list[int]:
        return nearest_vehicles(self.env.world, p.origin, self.k)


def insert_requests(
    routes: list[list[Stop]],
    world: EpisodeState,
    capacity: int,
    new: list[Passenger],
    windows: Windows | None = None,
    candidates: Callable[[Passenger], Iterable[int] | None] | None = None,
) -> None:
    """Put each new request, in the order given, into the route where it adds the least completion time (ties:
    the lowest vehicle index), among the vehicles ``candidates(request)`` names (default: all) and the routes
    where every stop keeps its window; a request that fits none is left out."""
    bases = {}  # each shuttle's route_base, until a request changes its route
    for p in new:
        best = None
        named = None if candidates is None else candidates(p)
        for s in world.shuttles if named is None else [world.shuttles[i] for i in named]:
            route = routes[s.index]
            if s.index not in bases:
                bases[s.index] = route_base(world, s, route, capacity, windows)
            base = bases[s.index]
            fit = None if base is None else added_cost(world, s, route, base[0], p, capacity, base[1])
            if fit is not None and (best is None or fit[0] < best[0]):
                best = (fit[0], s.index, fit[1])
        if best is not None:
            routes[best[1]] = best[2]
            del bases[best[1]]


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
    shuttle: Shuttle,
    t: int,
    route: list[Stop],
    stops: list[Stop],
    capacity: int,
    travel: Travel = MANHATTAN,
    windows: Windows | None = None,
) -> list[Stop] | None:
    """``route`` with ``stops`` (one stop, or a pickup and its drop-off in order) inserted where the
    total completion time grows least (ties: the earliest positions); None if no position respects capacity
    (and ``windows``). A request's pair of stops among requests already made is placed by ``_cheapest_pair``,
    each position priced from the route's timeline in constant time; any other, by timing every trial route."""
    fit = _cheapest(shuttle, t, route, stops, capacity, travel, windows)
    return None if fit is None else fit[0]


def _cheapest(shuttle, t, route, stops, capacity, travel, windows) -> tuple[list[Stop], int] | None:
    """``cheapest_insertion``'s route and its total completion time (``shuttle_cost``'s, windows aside)."""
    start, clock, onboard = shuttle.cell, t + shuttle.steps_left, len(shuttle.onboard)
    if len(stops) == 2 and all(stop.passenger.status != UNRELEASED for stop in (*route, *stops)):
        return _cheapest_pair(start, clock, onboard, route, stops, capacity, travel, windows)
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
        cost = route_cost(start, clock, trial, onboard, capacity, None, travel, windows)
        if cost is not None and (best_cost is None or cost < best_cost):
            best, best_cost = trial, cost
    return None if best is None else (best, best_cost)


NO_BOUND = 1 << 62  # the slack of a stop without a bound


@dataclass
class _Timeline:
    """A route timed from its start (node 0, then its stops 1..n): each node's place, arrival step, load after it
    and slack (steps it may be delayed within its bound); ``drops[m]``: the drop-offs among stops m+1..n;
    ``least_slack[m]``: the least slack among them."""

    places: list
    clocks: list[int]
    loads: list[int]
    slacks: list[int]
    total: int
    drops: list[int]
    least_slack: list[int]


def _due(windows: Windows | None, stop: Stop, travel: Travel) -> int:
    """The last step ``stop`` may be made at (``NO_BOUND``: none)."""
    bound = None if windows is None else windows.limit(stop, travel)
    return NO_BOUND if bound is None else bound


def _timeline(start, clock, onboard, route, capacity, travel, windows) -> _Timeline | None:
    """``route``'s timeline (as ``route_cost`` times it), or None if it breaks the seats or a bound."""
    line = _Timeline([start], [clock], [onboard], [NO_BOUND], 0, [], [])
    load, total = onboard, 0
    for stop in route:
        clock += travel.time(line.places[-1], stop.cell)
        load += 1 if stop.kind == PICKUP else -1
        bound = _due(windows, stop, travel)
        slack = NO_BOUND if bound == NO_BOUND else bound - clock
        if (stop.kind == PICKUP and load > capacity) or slack < 0:
            return None
        total += clock if stop.kind == DROPOFF else 0
        line.places.append(stop.cell)
        line.clocks.append(clock)
        line.loads.append(load)
        line.slacks.append(slack)
    line.total = total
    drops, least = 0, NO_BOUND
    line.drops, line.least_slack = [0] * (len(route) + 1), [NO_BOUND] * (len(route) + 1)
    for m in range(len(route) - 1, -1, -1):
        drops += route[m].kind == DROPOFF
        least = min(least, line.slacks[m + 1])
        line.drops[m], line.least_slack[m] = drops, least
    return line


def _cheapest_pair(start, clock, onboard, route, stops, capacity, travel, windows) -> tuple[list[Stop], int] | None:
    """``cheapest_insertion`` of a pickup and its drop-off among made requests: the pickup after node ``i`` of
    the route's timeline delays nodes i+1..j by ``shift`` (each needing the slack and a seat for it), the drop-off
    after node ``j`` delays the rest by ``tail`` (within their slack); each position's cost is the route's total
    plus those delays at the drop-offs they hold, plus the new drop-off's own step: the trial route's own total.
    The same routes as timing every trial (triangle inequality: an insertion never makes a stop earlier), in the
    same order; returned with that total."""
    line = _timeline(start, clock, onboard, route, capacity, travel, windows)
    if line is None:
        return None
    pickup, dropoff = stops
    time, places, clocks, n = travel.time, line.places, line.clocks, len(route)
    origin, destination = pickup.cell, dropoff.cell
    due_pickup, due_dropoff = (_due(windows, stop, travel) for stop in stops)
    direct = time(origin, destination)
    best, best_cost = None, None
    for i in range(n + 1):
        picked = clocks[i] + time(places[i], origin)
        if line.loads[i] + 1 > capacity or picked > due_pickup:
            continue
        shift = 0 if i == n else picked + time(origin, places[i + 1]) - clocks[i + 1]
        fullest, least = 0, NO_BOUND
        for j in range(i, n + 1):
            if j > i:  # node j rides between the two new stops
                fullest, least = max(fullest, line.loads[j]), min(least, line.slacks[j])
                if fullest + 1 > capacity or shift > least:
                    break  # a longer stretch between them holds this node too
                dropped = clocks[j] + shift + time(places[j], destination)
            else:
                dropped = picked + direct
            if dropped > due_dropoff:
                continue
            tail = 0 if j == n else dropped + time(destination, places[j + 1]) - clocks[j + 1]
            if tail > line.least_slack[j]:
                continue
            cost = line.total + shift * (line.drops[i] - line.drops[j]) + dropped + tail * line.drops[j]
            if best_cost is None or cost < best_cost:
                best, best_cost = (i, j), cost
    if best is None:
        return None
    i, j = best
    return route[:i] + [pickup] + route[i:j] + [dropoff] + route[j:], best_cost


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
