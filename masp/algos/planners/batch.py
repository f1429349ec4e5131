"""Batch assignment, ``batch_assign``: every ``every`` steps the requests still waiting for a pickup are
re-assigned to the fleet at once, after Alonso-Mora et al. (PNAS 2017, "On-demand high-capacity ride-sharing via
dynamic trip-vehicle assignment"):

1. request-vehicle pairs: each request with its ``k`` vehicles nearest by travel time (``nearest_vehicles``), and
   the vehicle the last batch gave it, where it fits the vehicle's base route within the seats and the time
   windows (``Windows``: pickup within ``max_wait``, drop-off within the direct trip time plus ``max_delay``);
2. trips: per vehicle, sets of up to ``max_trip`` of its requests, built up from size 1 (a set is tried only
   where each of its subsets one smaller is a trip), each inserted cheapest into the base route, its cost the
   completion time it adds (``route_cost``, each new drop-off counted from now), at most ``MAX_TRIPS`` a vehicle
   (the cheapest);
3. the assignment: each vehicle takes at most one trip and each request is in at most one, a request left out
   costing ``penalty`` (one the last batch assigned, ``KEEP`` times that: it stays assigned wherever it still
   fits), solved by OR-Tools CP-SAT on one worker with a fixed seed and a deterministic-time limit (so the same
   world gives the same plan on any machine); where CP-SAT finds nothing, the greedy choice (``greedy``) is taken
   and ``fallbacks`` counts it;
4. rebalancing: the vehicles left with nothing to do head for the origins of the requests left out, one each,
   by the least total travel time (scipy's ``linear_sum_assignment``).

A vehicle's base route is what the batch does not re-assign: its onboard passengers' drop-offs and the leading
stops of its route it makes before the next batch (a pickup there happens whatever this batch decides), in their
planned order. Between batches vehicles follow their routes; a request made meanwhile waits for the next batch.
"""

from __future__ import annotations

from dataclasses import dataclass

from masp.algos.planners.heuristics import PICKUP, Stop
from masp.algos.planners.insertion import (
    DEFAULT,
    RoutePolicy,
    Windows,
    added_cost,
    check_window_options,
    env_windows,
    nearest_vehicles,
    route_base,
    shuttle_cost,
)
from masp.core import validation
from masp.envs.shuttle.config import MAX_SHUTTLES, MAX_STEPS
from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.envs.shuttle.types import WAITING, Cell, EpisodeState, Passenger

MAX_TRIPS = 200  # trips enumerated per vehicle and batch, the cheapest kept: bounds the model at 200 x N variables
MAX_TRIP = 4  # the largest trip option: C(requests, 4) sets per vehicle is already past MAX_TRIPS
KEEP = 10  # a request the last batch assigned costs this many penalties left out: it stays assigned where it fits
MAX_DETERMINISTIC_TIME = 1000.0  # CP-SAT's deterministic-time option, far above a step's worth


@dataclass(frozen=True)
class Trip:
    """Requests one vehicle serves, its route with them inserted, and the completion time they add (their own
    drop-offs counted from now)."""

    vehicle: int
    requests: tuple[Passenger, ...]
    cost: int
    route: list[Stop]


class BatchAssignDispatcher(RoutePolicy):
    """Re-assigns every waiting request each ``every`` steps by trips and CP-SAT; see the module."""

    name = "batch_assign"

    def __init__(
        self,
        every: int = 3,
        k: int = 10,
        max_trip: int = 2,
        max_wait: int | str | None = DEFAULT,
        max_delay: int | str | None = DEFAULT,
        penalty: int = 10_000,
        max_deterministic_time: float = 1.0,
        seed: int = 0,
    ) -> None:
        validation.integer("every", every, 1, MAX_STEPS)
        validation.integer("k", k, 1, MAX_SHUTTLES)
        validation.integer("max_trip", max_trip, 1, MAX_TRIP)
        check_window_options(max_wait, max_delay)
        validation.integer("penalty", penalty, 1, MAX_STEPS)
        validation.number("max_deterministic_time", max_deterministic_time, 0, MAX_DETERMINISTIC_TIME, open_low=True)
        validation.seed("seed", seed)
        self.every, self.k, self.max_trip = every, k, max_trip
        self.max_wait, self.max_delay = max_wait, max_delay
        self.penalty, self.max_deterministic_time, self.seed = penalty, max_deterministic_time, seed
        self.fallbacks = 0

    def reset(self, env: ShuttleParallelEnv, seed: int | None = None) -> None:
        super().reset(env, seed)
        self.windows = env_windows(env, self.max_wait, self.max_delay)
        self.assigned: dict[int, int] = {}  # id(request) -> the vehicle the last batch gave it
        self.heading_for: dict[int, Cell] = {}  # idle vehicle -> the origin it rebalances to

    def targets(self) -> list[Cell | None]:
        world = self.env.world
        self._reconcile()
        if world.t % self.every == 0:
            self.batch()
        for i, place in list(self.heading_for.items()):
            vehicle = world.shuttles[i]
            if vehicle.cell == place and vehicle.steps_left == 0:
                del self.heading_for[i]
        return [route[0].cell if route else self.heading_for.get(i) for i, route in enumerate(self.routes)]

    def batch(self) -> None:
        """Re-assign the waiting requests, then rebalance the idle vehicles (the module's steps 1-4)."""
        world, capacity = self.env.world, self.env.config.capacity
        bases = [self._base(i) for i in range(len(world.shuttles))]
        fixed = {id(stop.passenger) for base in bases for stop in base if stop.kind == PICKUP}
        requests = sorted(
            (p for p in world.waiting if p.status == WAITING and id(p) not in fixed),
            key=lambda p: (p.request_time, p.index),
        )
        trips = enumerate_trips(world, capacity, bases, requests, self._pairs(requests), self.windows, self.max_trip)
        penalties = {id(p): self.penalty * (KEEP if id(p) in self.assigned else 1) for p in requests}
        chosen = self.assign(trips, penalties)
        self.routes = bases
        self.assigned = {}
        for trip in chosen:
            self.routes[trip.vehicle] = trip.route
            self.assigned.update((id(p), trip.vehicle) for p in trip.requests)
        left = [p for p in requests if id(p) not in self.assigned]
        self.heading_for = rebalance(world, [i for i, route in enumerate(self.routes) if not route], left)

    def _base(self, i: int) -> list[Stop]:
        """Vehicle ``i``'s route without the pickups this batch re-assigns (see the module)."""
        world, route = self.env.world, self.routes[i]
        times: list[int] = []
        shuttle_cost(world, world.shuttles[i], route, self.env.config.capacity, times=times)
        kept = set()
        for stop, clock in zip(route, times):
            if clock > world.t + self.every:
                break
            kept.add(id(stop.passenger))
        onboard = {id(p) for p in world.shuttles[i].onboard}
        return [stop for stop in route if id(stop.passenger) in kept or id(stop.passenger) in onboard]

    def _pairs(self, requests: list[Passenger]) -> list[list[Passenger]]:
        """Per vehicle, the requests it is a candidate for (its ``k`` nearest, and the last batch's choice)."""
        world = self.env.world
        pairs: list[list[Passenger]] = [[] for _ in world.shuttles]
        for p in requests:
            vehicles = nearest_vehicles(world, p.origin, self.k)
            last = self.assigned.get(id(p))
            if last is not None and last not in vehicles:
                vehicles.append(last)
            for i in vehicles:
                pairs[i].append(p)
        return pairs

    def assign(self, trips: list[Trip], penalties: dict[int, int]) -> list[Trip]:
        """The trips CP-SAT chooses (``solve_assignment``), or the greedy choice where it finds none."""
        chosen = solve_assignment(trips, penalties, self.seed, self.max_deterministic_time)
        if chosen is None:
            self.fallbacks += 1
            chosen = greedy(trips, penalties)
        return chosen


def enumerate_trips(
    world: EpisodeState,
    capacity: int,
    bases: list[list[Stop]],
    requests: list[Passenger],
    pairs: list[list[Passenger]],
    windows: Windows | None,
    max_trip: int,
) -> list[Trip]:
    """Every vehicle's trips of up to ``max_trip`` of its requests in ``pairs`` (the module's step 2), at most
    ``MAX_TRIPS`` a vehicle: singles first, then larger sets, the cheapest of each size first."""
    order = {id(p): n for n, p in enumerate(requests)}  # a set's requests in this order
    trips: list[Trip] = []
    for s, base_route, mine in zip(world.shuttles, bases, pairs):
        base = route_base(world, s, base_route, capacity, windows)
        if base is None or not mine:
            continue
        cost, relaxed = base
        size: dict[tuple[int, ...], Trip] = {}
        for p in mine:
            fit = added_cost(world, s, base_route, cost, p, capacity, relaxed)
            if fit is not None:
                size[(order[id(p)],)] = Trip(s.index, (p,), int(fit[0]) - world.t, fit[1])
        kept = sorted(size.values(), key=lambda trip: trip.cost)[:MAX_TRIPS]
        size = {key: trip for key, trip in size.items() if trip in kept}
        members = {key[0]: size[key].requests[0] for key in sorted(size)}
        for _ in range(2, max_trip + 1):
            size = _larger(world, s, cost, capacity, relaxed, size, members, MAX_TRIPS - len(kept))
            if not size:
                break
            kept += sorted(size.values(), key=lambda trip: trip.cost)
        trips += kept
    return trips


def _larger(
    world: EpisodeState,
    shuttle,
    base_cost: float,
    capacity: int,
    windows: Windows | None,
    smaller: dict[tuple[int, ...], Trip],
    members: dict[int, Passenger],
    room: int,
) -> dict[tuple[int, ...], Trip]:
    """The trips one request larger than ``smaller``'s (each keyed by its requests' places in the batch), of the
    requests ``members`` (the vehicle's single trips, by place): each set whose every subset one smaller is a
    trip, its route the cheapest of inserting each member last into the others' route; at most ``room``."""
    larger: dict[tuple[int, ...], Trip] = {}
    for key in smaller:
        for n in members:
            if n <= key[-1]:
                continue
            if len(larger) >= room:
                return larger
            grown = (*key, n)
            subsets = [grown[:j] + grown[j + 1 :] for j in range(len(grown))]
            if any(subset not in smaller for subset in subsets):
                continue
            best = None
            for subset, last in zip(subsets, grown):
                fit = added_cost(world, shuttle, smaller[subset].route, base_cost, members[last], capacity, windows)
                if fit is not None and (best is None or fit[0] < best[0]):
                    best = fit
            if best is not None:
                cost = int(best[0]) - world.t * len(grown)  # each drop-off counted from now
                larger[grown] = Trip(shuttle.index, tuple(members[m] for m in grown), cost, best[1])
    return larger


def solve_assignment(trips: list[Trip], penalties: dict[int, int], seed: int, max_time: float) -> list[Trip] | None:
    """The trips of least total cost plus ``penalties`` of the requests left out, each vehicle taking at most one
    and each request in at most one, by CP-SAT (one worker, ``seed``, ``max_time`` deterministic time, the greedy
    choice as its hint); None where it finds no solution in that time."""
    from ortools.sat.python import cp_model

    if not trips:
        return []
    model = cp_model.CpModel()
    chosen = [model.new_bool_var(f"trip_{n}") for n in range(len(trips))]
    by_vehicle: dict[int, list] = {}
    by_request: dict[int, list] = {}
    for trip, x in zip(trips, chosen):
        by_vehicle.setdefault(trip.vehicle, []).append(x)
        for p in trip.requests:
            by_request.setdefault(id(p), []).append(x)
    for group in (*by_vehicle.values(), *by_request.values()):
        model.add_at_most_one(group)
    model.minimize(sum(_value(trip, penalties) * x for trip, x in zip(trips, chosen)))
    hinted = {id(trip) for trip in greedy(trips, penalties)}
    for trip, x in zip(trips, chosen):
        model.add_hint(x, id(trip) in hinted)
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = seed
    solver.parameters.max_deterministic_time = max_time
    if solver.solve(model) not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return None
    return [trip for trip, x in zip(trips, chosen) if solver.boolean_value(x)]


def _value(trip: Trip, penalties: dict[int, int]) -> int:
    """What choosing ``trip`` changes in the objective: its cost, less the penalties its requests no longer cost."""
    return trip.cost - sum(penalties[id(p)] for p in trip.requests)


def greedy(trips: list[Trip], penalties: dict[int, int]) -> list[Trip]:
    """Trips by their value (``_value``, ties to the earlier listed), each taken where its vehicle and requests
    are still free."""
    taken_vehicles: set[int] = set()
    taken_requests: set[int] = set()
    chosen = []
    for trip in sorted(trips, key=lambda trip: _value(trip, penalties)):
        ids = [id(p) for p in trip.requests]
        if trip.vehicle in taken_vehicles or any(i in taken_requests for i in ids):
            continue
        chosen.append(trip)
        taken_vehicles.add(trip.vehicle)
        taken_requests.update(ids)
    return chosen


def rebalance(world: EpisodeState, idle: list[int], left: list[Passenger]) -> dict[int, Cell]:
    """Idle vehicle -> the origin of a request left out it heads for: one vehicle a request, the least total
    travel time (scipy's ``linear_sum_assignment``)."""
    if not idle or not left:
        return {}
    import numpy as np
    from scipy.optimize import linear_sum_assignment

    # at most MAX_SHUTTLES x MAX_REQUESTS (4,096 x 10,000) costs: within memory
    time, shuttles = world.travel.time, world.shuttles
    costs = np.array([[shuttles[i].steps_left + time(shuttles[i].cell, p.origin) for p in left] for i in idle])
    rows, columns = linear_sum_assignment(costs)
    return {idle[r]: left[c].origin for r, c in zip(rows.tolist(), columns.tolist())}
