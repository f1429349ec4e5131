"""The city dispatchers: ``insertion_knn`` (cheapest insertion among a request's k nearest vehicles) and
``batch_assign`` (trips re-assigned by CP-SAT every few steps), and the time windows both keep (``Windows``)."""

from __future__ import annotations

import itertools
import re
from types import SimpleNamespace

import numpy as np
import pytest

from masp.algos.planners.batch import (
    BatchAssignDispatcher,
    Trip,
    enumerate_trips,
    greedy,
    solve_assignment,
)
from masp.algos.planners.heuristics import DROPOFF, PICKUP, Stop
from masp.algos.planners.insertion import Windows, cheapest_insertion, nearest_vehicles, route_cost, shuttle_cost
from masp.algos.planners.registry import make_planner
from masp.core.episode import play_episode
from masp.envs import shuttle_v0
from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.types import ONBOARD, WAITING, EpisodeState, NetworkVehicle, Passenger
from masp.networks import NetworkTravel, RoadNetwork, random_network

pytest.importorskip("ortools")

# A line of nodes 0 - 1 - ... - 9, one step between neighbours either way.
LINE = RoadNetwork.from_edges(
    [(x, 0) for x in range(10)], [(a, b, 1) for x in range(9) for a, b in ((x, x + 1), (x + 1, x))]
)
TRAVEL = NetworkTravel(LINE)
NETWORK_ENV = dict(observation="full", action_mode="stop", stay_action=True, guidance="off", reward="service")


def request(index: int, origin: int, destination: int, request_time: int = 0, status: str = WAITING) -> Passenger:
    return Passenger(index, origin, destination, request_time, status=status)


def line_env(vehicles, waiting, t=0, capacity=2, max_wait=None):
    """A stand-in for an env on ``LINE``: its world, config and agents."""
    world = EpisodeState(t=t, passengers=list(waiting), shuttles=list(vehicles), waiting=list(waiting), travel=TRAVEL)
    agents = [f"shuttle_{v.index}" for v in vehicles]
    config = build_config(n_shuttles=len(vehicles), capacity=capacity, max_wait=max_wait, **NETWORK_ENV)
    return SimpleNamespace(world=world, config=config, possible_agents=agents, agents=agents)


def trip(p: Passenger) -> list[Stop]:
    return [Stop(p, PICKUP), Stop(p, DROPOFF)]


# -- the windows --------------------------------------------------------------------------------------------


def test_a_pickup_is_due_by_max_wait_and_a_drop_off_by_the_direct_trip_plus_max_delay():
    p = request(0, 4, 7, request_time=2)  # from a vehicle at node 0 at t = 2: picked up at 6, dropped at 9
    assert route_cost(0, 2, trip(p), 0, 1, travel=TRAVEL, windows=Windows(4, None)) == 9  # pickup at 2 + 4
    assert route_cost(0, 2, trip(p), 0, 1, travel=TRAVEL, windows=Windows(3, None)) is None
    assert route_cost(0, 2, trip(p), 0, 1, travel=TRAVEL, windows=Windows(None, 4)) == 9  # drop-off at 2 + 3 + 4
    assert route_cost(0, 2, trip(p), 0, 1, travel=TRAVEL, windows=Windows(None, 3)) is None
    times: list[int] = []
    assert route_cost(0, 2, trip(p), 0, 1, travel=TRAVEL, times=times) == 9 and times == [6, 9]


def test_a_stop_the_past_made_late_bounds_its_own_delay_but_does_not_block_the_route():
    rider = request(0, 0, 9, status=ONBOARD)  # due at 0 + 9 + 3 = 12, but its vehicle at node 0 at t = 4 makes 13
    vehicle = NetworkVehicle(0, node=0, onboard=[rider])
    world = line_env([vehicle], [], t=4).world
    windows = Windows(max_wait=5, max_delay=3)
    route = [Stop(rider, DROPOFF)]
    times: list[int] = []
    assert shuttle_cost(world, vehicle, route, 2, windows) is None  # late: the strict windows refuse the route
    assert shuttle_cost(world, vehicle, route, 2, times=times) == 13
    relaxed = windows.relaxed(route, times, TRAVEL)
    assert shuttle_cost(world, vehicle, route, 2, relaxed) == 13
    on_the_way = request(1, 3, 5, request_time=4)  # picked up at 7, dropped at 9 (its bound), the rider still at 13
    assert route_cost(0, 4, trip(on_the_way) + route, 1, 2, None, TRAVEL, windows) is None
    assert route_cost(0, 4, trip(on_the_way) + route, 1, 2, None, TRAVEL, relaxed) == 9 + 13
    back = request(2, 3, 1, request_time=4)  # in time itself, but the rider then at 17: later than planned
    assert route_cost(0, 4, trip(back) + route, 1, 2, None, TRAVEL, relaxed) is None
    assert windows.relaxed(route, [12], TRAVEL) is windows  # a stop on time is not relaxed


def every_trial(shuttle, t, route, stops, capacity, travel, windows):
    """Cheapest insertion by timing every trial route (what ``cheapest_insertion`` must equal)."""
    best = None
    for i in range(len(route) + 1):
        for j in range(i, len(route) + 1):
            trial = route[:i] + [stops[0]] + route[i:j] + [stops[1]] + route[j:]
            cost = route_cost(shuttle.cell, t + shuttle.steps_left, trial, len(shuttle.onboard), capacity, None,
                              travel, windows)  # fmt: skip
            if cost is not None and (best is None or cost < best[0]):
                best = (cost, trial)
    return None if best is None else best[1]


def test_the_cheapest_pair_insertion_places_a_request_where_timing_every_trial_does():
    network = random_network(12, seed=5)
    travel = NetworkTravel(network)
    rng = np.random.default_rng(0)
    found = 0
    for case in range(600):
        riders = [request(k, int(rng.integers(12)), int(rng.integers(12)), status=ONBOARD) for k in range(2)]
        waiting = [request(2 + k, *map(int, rng.integers(12, size=2)), int(rng.integers(-5, 5))) for k in range(3)]
        route = [Stop(p, DROPOFF) for p in riders]
        for p in waiting:  # each request's pickup before its drop-off, at random places
            route.insert(int(rng.integers(len(route) + 1)), Stop(p, DROPOFF))
            route.insert(int(rng.integers(route.index(Stop(p, DROPOFF)) + 1)), Stop(p, PICKUP))
        vehicle = NetworkVehicle(0, node=int(rng.integers(12)), steps_left=int(rng.integers(3)), onboard=riders)
        new = request(9, *map(int, rng.integers(12, size=2)), int(rng.integers(0, 5)))
        capacity = int(rng.integers(2, 5))
        windows = None if case % 3 == 0 else Windows(int(rng.integers(5, 30)), int(rng.integers(0, 30)))
        if case % 3 == 2:  # tight windows, relaxed to the route as planned: its late stops have no slack at all
            times: list[int] = []
            route_cost(vehicle.cell, 3 + vehicle.steps_left, route, 2, capacity, None, travel, times=times)
            windows = windows.relaxed(route, times, travel)
        got = cheapest_insertion(vehicle, 3, route, trip(new), capacity, travel, windows)
        assert got == every_trial(vehicle, 3, route, trip(new), capacity, travel, windows), case
        found += got is not None
    assert 100 < found < 500  # both outcomes seen: some requests fit, others do not


# -- insertion_knn ------------------------------------------------------------------------------------------


def test_the_nearest_vehicles_count_the_steps_left_on_an_edge():
    vehicles = [NetworkVehicle(0, node=5), NetworkVehicle(1, node=2, steps_left=2), NetworkVehicle(2, node=1)]
    world = line_env(vehicles, []).world
    assert nearest_vehicles(world, 3, 1) == [0]  # 2 steps; vehicle 1 is 3 (2 + 1), vehicle 2 is 2: ties to index 0
    assert nearest_vehicles(world, 3, 2) == [0, 2]
    assert nearest_vehicles(world, 0, 2) == [1, 2]  # vehicle 2 is 1 step away, vehicle 1 is 4, vehicle 0 is 5
    assert nearest_vehicles(world, 0, 3) == [0, 1, 2]


def network_options(vehicles: int, seed: int = 1, **extra) -> dict:
    options = dict(network=random_network(40, seed=seed), n_shuttles=vehicles, capacity=3, demand="poisson")
    return {**options, **NETWORK_ENV, "poisson_rate": 0.5, "poisson_horizon": 50, "max_cycles": 60, **extra}


def actions_of(name: str, env_options: dict, seed: int = 0, **planner_options) -> list[dict]:
    env = shuttle_v0.parallel_env(**env_options)
    steps = []
    play_episode(env, make_planner(name, **planner_options), seed=seed, on_step=lambda step: steps.append(step.actions))
    return steps


def test_insertion_knn_with_k_at_least_the_fleet_and_no_windows_makes_dispatchs_choices():
    options = network_options(4, poisson_rate=0.8)
    dispatch = actions_of("dispatch", options)
    assert actions_of("insertion_knn", options, k=4) == dispatch
    assert actions_of("insertion_knn", options, k=9, max_wait=None) == dispatch
    assert actions_of("insertion_knn", options, k=1) != dispatch  # the pruning changes choices


# -- every route within the seats and the windows -----------------------------------------------------------


def stop_times(policy) -> dict[tuple[int, str], int]:
    """Every planned stop's step, by (passenger, kind), over the policy's routes now."""
    world, capacity = policy.env.world, policy.env.config.capacity
    planned = {}
    for s, route in zip(world.shuttles, policy.routes):
        times: list[int] = []
        assert shuttle_cost(world, s, route, capacity, times=times) is not None  # within the seats
        planned.update(((id(stop.passenger), stop.kind), clock) for stop, clock in zip(route, times))
    return planned


def checked_play(name: str, env, seed: int, **planner_options) -> int:
    """Play one episode, checking at each step that every planned stop is due by its window, or (a stop the past
    made late) no later than it was already planned; the number of stops checked."""
    policy = make_planner(name, **planner_options)
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed)
    windows, checked = policy.windows, 0
    while env.agents:
        policy._reconcile()  # what the step's plan starts from (done again inside: a no-op then)
        before = stop_times(policy)
        actions = policy.act(observations, infos)
        for s, route in zip(env.world.shuttles, policy.routes):
            times: list[int] = []
            shuttle_cost(env.world, s, route, env.config.capacity, times=times)
            for stop, clock in zip(route, times):
                bound = windows.limit(stop, env.world.travel)
                assert clock <= max(bound, before.get((id(stop.passenger), stop.kind), bound)), (env.world.t, stop)
                checked += 1
        observations, _, _, _, infos = env.step(actions)
    return checked


@pytest.mark.parametrize("name", ["insertion_knn", "batch_assign"])
def test_every_route_keeps_the_seats_and_the_windows_on_a_road_network(name):
    env = shuttle_v0.parallel_env(**network_options(5, seed=2, poisson_rate=1.0))
    assert checked_play(name, env, seed=3, k=3, max_wait=6) > 500


@pytest.mark.parametrize("name", ["insertion_knn", "batch_assign"])
def test_every_route_keeps_the_seats_and_the_windows_on_the_grid(name):
    options = dict(n_shuttles=3, grid_size=8, capacity=2, demand="poisson", poisson_rate=0.6, poisson_horizon=40)
    env = shuttle_v0.parallel_env(**options, max_cycles=50, max_wait=8, guidance="off", action_mode="turn")
    assert checked_play(name, env, seed=1) > 200  # max_wait from the env's config, max_delay twice it


# -- batch_assign -------------------------------------------------------------------------------------------


def tiny_instance():
    """Three vehicles on the line and four requests, where pairing two in one vehicle pays."""
    vehicles = [NetworkVehicle(0, node=0), NetworkVehicle(1, node=4), NetworkVehicle(2, node=9, steps_left=1)]
    requests = [request(0, 1, 5), request(1, 2, 6), request(2, 5, 8), request(3, 8, 3, request_time=0)]
    return line_env(vehicles, requests, max_wait=4).world, requests


def objective(trips: list[Trip], penalties: dict[int, int]) -> int:
    served = {id(p) for trip in trips for p in trip.requests}
    return sum(trip.cost for trip in trips) + sum(cost for i, cost in penalties.items() if i not in served)


def brute_force(trips: list[Trip], penalties: dict[int, int]) -> int:
    """The least objective over every set of trips with each vehicle and request at most once."""
    best = objective([], penalties)
    for size in range(1, len({trip.vehicle for trip in trips}) + 1):
        for chosen in itertools.combinations(trips, size):
            vehicles = [trip.vehicle for trip in chosen]
            served = [id(p) for trip in chosen for p in trip.requests]
            if len(set(vehicles)) == len(vehicles) and len(set(served)) == len(served):
                best = min(best, objective(list(chosen), penalties))
    return best


@pytest.mark.parametrize("penalty", [6, 40])
def test_the_cp_sat_assignment_is_the_brute_force_optimum_of_the_trips(penalty):
    world, requests = tiny_instance()
    windows = Windows(max_wait=4, max_delay=8)
    bases = [[] for _ in world.shuttles]
    pairs = [list(requests) for _ in world.shuttles]
    trips = enumerate_trips(world, 2, bases, requests, pairs, windows, max_trip=2)
    sizes = {trip.vehicle: sorted(len(t.requests) for t in trips if t.vehicle == trip.vehicle) for trip in trips}
    assert any(size == 2 for sizes_ in sizes.values() for size in sizes_)  # pairs were enumerated
    for trip in trips:  # each one's route serves its requests, each once, within the windows
        assert len({id(p) for p in trip.requests}) == len(trip.requests) and len(trip.route) == 2 * len(trip.requests)
        assert route_cost(world.shuttles[trip.vehicle].cell, 0, trip.route, 0, 2, None, TRAVEL, windows) is not None
        assert {id(stop.passenger) for stop in trip.route} == {id(p) for p in trip.requests}
    penalties = {id(p): penalty for p in requests}
    chosen = solve_assignment(trips, penalties, seed=0, max_time=10.0)
    assert objective(chosen, penalties) == brute_force(trips, penalties)
    assert objective(greedy(trips, penalties), penalties) >= objective(chosen, penalties)


def test_a_trip_of_two_needs_both_requests_as_trips_of_one():
    world, requests = tiny_instance()
    windows = Windows(max_wait=4, max_delay=8)
    trips = enumerate_trips(world, 2, [[], [], []], requests, [list(requests)] * 3, windows, max_trip=2)
    singles = {(trip.vehicle, trip.requests[0].index) for trip in trips if len(trip.requests) == 1}
    for trip in trips:
        assert all((trip.vehicle, p.index) in singles for p in trip.requests)
    assert (0, 3) not in singles  # node 8 is 8 steps from vehicle 0: past max_wait


def test_an_idle_vehicle_heads_for_a_request_no_vehicle_can_reach_in_time():
    far = request(0, 9, 5)  # 9 steps from vehicle 0 and 5 from vehicle 1 at node 4: max_wait 3 rules both out
    near = request(1, 5, 6)  # vehicle 1 takes it
    env = line_env([NetworkVehicle(0, node=0), NetworkVehicle(1, node=4)], [far, near], max_wait=3)
    policy = BatchAssignDispatcher()
    policy.reset(env)
    assert policy.targets() == [9, 5]  # vehicle 0 rebalances toward the origin of the request left out
    assert policy.routes[0] == [] and [stop.passenger for stop in policy.routes[1]] == [near, near]


def test_a_request_the_last_batch_assigned_stays_assigned_before_a_cheaper_newcomer():
    first = request(0, 5, 6)
    env = line_env([NetworkVehicle(0, node=0)], [first])
    policy = BatchAssignDispatcher(every=1, k=1, max_trip=1)
    policy.reset(env)
    assert policy.targets() == [5] and policy.assigned == {id(first): 0}
    world = env.world
    world.t, world.shuttles[0].node = 1, 1  # a step on, toward node 5
    newcomer = request(1, 0, 2, request_time=1)  # 3 steps from now to its drop-off, where the first needs 5
    world.passengers.append(newcomer)
    world.waiting.append(newcomer)
    assert policy.targets() == [5] and policy.assigned == {id(first): 0}


def test_where_cp_sat_finds_nothing_the_greedy_choice_is_taken_and_counted(monkeypatch):
    from masp.algos.planners import batch

    p = request(0, 3, 6)
    env = line_env([NetworkVehicle(0, node=0), NetworkVehicle(1, node=9)], [p])
    policy = BatchAssignDispatcher()
    policy.reset(env)
    monkeypatch.setattr(batch, "solve_assignment", lambda *args: None)
    assert policy.targets() == [3, None] and policy.fallbacks == 1  # vehicle 0 drops it at step 6, vehicle 1 at 9


def test_two_idle_vehicles_split_the_requests_left_out_by_the_least_total_travel_time():
    left = [request(0, 9, 8), request(1, 3, 4)]  # max_wait 1: neither vehicle is that near, both are left out
    vehicles = [NetworkVehicle(0, node=1), NetworkVehicle(1, node=6)]
    env = line_env(vehicles, left, max_wait=1)
    policy = BatchAssignDispatcher()
    policy.reset(env)
    # vehicle 0 to node 3 and vehicle 1 to node 9 take 2 + 3 steps; the other way round, 8 + 3
    assert policy.targets() == [3, 9]


def test_the_base_route_keeps_the_stops_made_before_the_next_batch_and_the_onboard_drop_offs():
    rider, soon, later = request(0, 0, 8, status=ONBOARD), request(1, 3, 1), request(2, 4, 6)
    vehicle = NetworkVehicle(0, node=0, onboard=[rider])
    policy = BatchAssignDispatcher(every=3)
    policy.reset(line_env([vehicle], [soon, later], capacity=3))
    policy.routes = [
        [Stop(soon, PICKUP), Stop(later, PICKUP), Stop(soon, DROPOFF), Stop(later, DROPOFF), Stop(rider, DROPOFF)]
    ]
    # soon is picked up at step 3 (the next batch's): kept with its drop-off; later, at step 4, is re-assigned
    assert policy._base(0) == [Stop(soon, PICKUP), Stop(soon, DROPOFF), Stop(rider, DROPOFF)]


def test_a_request_stays_a_candidate_of_the_vehicle_the_last_batch_gave_it():
    p = request(0, 1, 2)
    vehicles = [NetworkVehicle(0, node=1), NetworkVehicle(1, node=9)]
    policy = BatchAssignDispatcher(k=1)
    policy.reset(line_env(vehicles, [p]))
    assert policy._pairs([p]) == [[p], []]
    policy.assigned = {id(p): 1}
    assert policy._pairs([p]) == [[p], [p]]


def test_batch_assign_plays_the_same_actions_twice_and_reassigns_only_every_few_steps():
    options = network_options(5, seed=4, poisson_rate=1.0)
    first = actions_of("batch_assign", options, seed=2, k=3, every=2, max_wait=8)
    assert actions_of("batch_assign", options, seed=2, k=3, every=2, max_wait=8) == first
    assert actions_of("batch_assign", options, seed=2, k=3, every=3, max_wait=8) != first


# -- options ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "options", "message"),
    [
        ("insertion_knn", {"k": 5000}, "k must be an integer in [1, 4096] (masp's limit on shuttles in one env)"),
        ("insertion_knn", {"k": 0}, "k must be an integer >= 1, got 0"),
        ("insertion_knn", {"max_wait": -1}, "max_wait must be None or an integer >= 0, got -1"),
        ("insertion_knn", {"max_delay": 2.5}, "max_delay must be None or an integer >= 0, got 2.5"),
        ("batch_assign", {"every": 0}, "every must be an integer >= 1, got 0"),
        ("batch_assign", {"max_trip": 5}, "max_trip must be an integer in [1, 4], got 5"),
        ("batch_assign", {"max_deterministic_time": 0}, "max_deterministic_time must be a finite number in (0, 1000]"),
        ("batch_assign", {"seed": -1}, "seed must be an integer >= 0, got -1"),
    ],
)
def test_bad_options_are_refused_in_one_line(name, options, message):
    with pytest.raises(ValueError, match="^" + re.escape(message)) as error:
        make_planner(name, **options)
    assert "\n" not in str(error.value)
