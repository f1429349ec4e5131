"""The planners and routing solvers route by the world's travel times (``masp.networks.travel``), not by
Manhattan distances: on a road network where the nearest stop as the crow flies is the farthest by road,
every one of them chooses by road, and a vehicle mid-edge counts the steps it still needs."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from masp.algos.darp.exact import solve_exact
from masp.algos.darp.grid import solve_grid_darp
from masp.algos.darp.requests import GridRequest
from masp.algos.planners.heuristics import DROPOFF, PICKUP, NearestPolicy, Stop, stop_action
from masp.algos.planners.insertion import InsertionDispatcher, route_cost, shuttle_cost
from masp.algos.planners.registry import make_planner
from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.types import WAITING, EpisodeState, NetworkVehicle, Passenger
from masp.networks import MANHATTAN, NetworkTravel, RoadNetwork

# Node 1 sits beside node 0 but its road from 0 is slow (9 steps, 1 back); node 2 is far off but one step
# away both ways; node 3 is two steps past node 2 and one from node 0.
ROADS = RoadNetwork.from_edges(
    [(0, 0), (1, 0), (50, 0), (60, 0)],
    [(0, 1, 9), (0, 2, 1), (2, 3, 2), (3, 0, 1), (1, 0, 1), (2, 0, 1)],
)
TRAVEL = NetworkTravel(ROADS)


def request(index: int, origin: int, destination: int, request_time: int = 0) -> Passenger:
    return Passenger(index, origin, destination, request_time, status=WAITING)


def network_env(vehicles, waiting, t=0, capacity=2):
    """A stand-in for an env on ``ROADS``: its world (with the network's travel), config and agents."""
    world = EpisodeState(t=t, passengers=list(waiting), shuttles=list(vehicles), waiting=list(waiting), travel=TRAVEL)
    agents = [f"shuttle_{v.index}" for v in vehicles]
    config = build_config(
        n_shuttles=len(vehicles),
        capacity=capacity,
        guidance="off",
        action_mode="stop",
        observation="full",
        stay_action=True,
    )
    return SimpleNamespace(world=world, config=config, possible_agents=agents, agents=agents)


def test_the_travel_times_are_the_roads_not_the_distances_between_the_points():
    assert (TRAVEL.time(0, 1), TRAVEL.time(0, 2), TRAVEL.time(0, 3), TRAVEL.time(1, 3)) == (9, 1, 3, 4)
    assert TRAVEL.matrix([0, 1, 2]).tolist() == [[0, 9, 1], [1, 0, 2], [1, 10, 0]]
    assert MANHATTAN.matrix([(0, 0), (2, 3)]).tolist() == [[0, 5], [5, 0]]
    with pytest.raises(ValueError, match=r"network must be a masp\.networks\.RoadNetwork, got dict"):
        NetworkTravel({})


def test_nearest_heads_for_the_stop_nearest_by_road_and_counts_the_steps_left_on_an_edge():
    beside, far = request(0, 1, 3), request(1, 2, 3)
    env = network_env([NetworkVehicle(0, node=0)], [beside, far])
    policy = NearestPolicy()
    policy.reset(env)
    assert policy.targets() == [2]  # 1 step by road, where node 1 (a metre away) is 9
    # Two vehicles: the one at node 0 is 1 step from node 2; the one heading to node 0, 3 steps out, is 4.
    env = network_env([NetworkVehicle(0, node=0, steps_left=3), NetworkVehicle(1, node=0)], [far])
    policy.reset(env)
    assert policy.targets() == [None, 2]


def test_a_route_is_timed_by_road_from_the_moment_the_vehicle_reaches_its_node():
    p = request(0, 2, 3)
    stops = [Stop(p, PICKUP), Stop(p, DROPOFF)]
    assert route_cost(0, 10, stops, 0, 1, travel=TRAVEL) == 10 + 1 + 2
    world = network_env([NetworkVehicle(0, node=0, steps_left=4)], [p], t=10).world
    assert shuttle_cost(world, world.shuttles[0], stops, 1) == 10 + 4 + 1 + 2


def test_the_insertion_dispatcher_gives_a_request_to_the_vehicle_nearest_by_road():
    p = request(0, 2, 3)
    # Vehicle 0 stands at node 1 (2 steps from node 2 by road, through node 0), vehicle 1 at node 0 (1 step).
    env = network_env([NetworkVehicle(0, node=1), NetworkVehicle(1, node=0)], [p])
    policy = InsertionDispatcher()
    policy.reset(env)
    assert policy.targets() == [None, 2]


def test_a_stop_action_picks_the_listed_stop_nearest_by_road_and_an_idle_vehicle_goes_home():
    assert stop_action([3, 1, 0], 2, TRAVEL) == 2  # to node 2: 1 step from node 0, 2 from nodes 1 and 3
    assert stop_action([(0, 0), (5, 5)], (4, 4)) == 1  # the grid's Manhattan distances by default
    env = network_env([NetworkVehicle(0, node=2)], [])
    env.stop_targets = lambda agent: [2, 3, None, None]  # hold at 2, home at 3
    policy = NearestPolicy()
    policy.reset(env)
    assert policy.act({}, {}) == {"shuttle_0": 1}


def test_the_exact_solver_and_the_ortools_model_route_by_road():
    requests = [GridRequest(1, 3), GridRequest(2, 3)]
    # From node 0, by road: 2 (t=1) -> 3 (t=3, one served) -> 1 (t=13, via 0) -> 3 (t=17, via 0, 2): 3 + 17 = 20;
    # the other orders cost 26 (1, 2, 3), 30 (2, 1, 3) and 30 (1, 3, 2, 3).
    best = [(1, "pickup"), (1, "dropoff"), (0, "pickup"), (0, "dropoff")]
    exact = solve_exact(requests, 0, capacity=2, objective="service_time", travel=TRAVEL)
    assert (exact.sequence, exact.value, exact.distance) == (best, 20, 17)
    routed = solve_grid_darp(requests, [0], 2, objective="service_time", open_routes=True, travel=TRAVEL)
    assert (routed.sequences, routed.dropoff_time, routed.vehicle_distance) == ([best], [17, 3], [17])


def test_the_lookahead_planners_refuse_a_road_network_in_one_line():
    env = network_env([NetworkVehicle(0, node=0)], [])
    with pytest.raises(ValueError, match="lookahead_insert steers by the grid's headings"):
        make_planner("lookahead_insert").reset(env)
