"""The grid DARP bridge and the published offline DARP formulation."""

from __future__ import annotations

import json
import random

import pytest

from masp.algos.darp import DarpSolveError, DarpSolverConfig, GridRequest, manhattan, paper_darp, solve_grid_darp
from masp.data import data_path

EPISODES = data_path("spec/paper_episodes.json")


def published_episodes() -> list[tuple[list[GridRequest], int]]:
    """The demands with a rerun of the published DARP, passengers in name order as it numbered them."""
    cases = []
    for episode in json.loads(EPISODES.read_text())["episodes"]:
        if "rerun_offline_darp_committed_code" not in episode:
            continue
        passengers = sorted(episode["passengers"], key=lambda p: p["name"])
        requests = [GridRequest(tuple(p["origin"]), tuple(p["destination"]), p["generate_step"]) for p in passengers]
        cases.append((requests, episode["rerun_offline_darp_committed_code"]["route_distance"]))
    return cases


def assert_consistent(solution, starts, open_routes=False):
    """Times follow the visit order at one cell per step, and the reported distance is the driven one."""
    for v, sequence in enumerate(solution.sequences):
        cell, clock, distance = starts[v], 0, 0
        for request, kind in sequence:
            r = solution.requests[request]
            target, at = (
                (r.origin, solution.pickup_time[request])
                if kind == "pickup"
                else (r.destination, solution.dropoff_time[request])
            )
            assert at >= clock + manhattan(cell, target)
            assert solution.vehicle[request] == v
            distance += manhattan(cell, target)
            cell, clock = target, at
        if sequence and not open_routes:
            distance += manhattan(cell, starts[v])
        assert solution.vehicle_distance[v] == distance
    for request, r in enumerate(solution.requests):
        assert solution.pickup_time[request] >= r.release_time
        assert solution.dropoff_time[request] - solution.pickup_time[request] >= r.trip_distance


@pytest.mark.parametrize(("requests", "distance"), published_episodes())
def test_paper_darp_matches_published_distance(requests, distance):
    solution = paper_darp(requests)
    assert solution.route_distance == distance
    assert_consistent(solution, [(5, 5)])
    assert sorted(r for r, kind in solution.sequences[0] if kind == "pickup") == list(range(6))


def test_published_cases_are_present():
    assert len(published_episodes()) == 10


def test_helpers_on_a_single_request():
    request = GridRequest(origin=(5, 7), destination=(8, 7), release_time=4)
    solution = solve_grid_darp([request], [(5, 5)], 1, objective="service_time")
    assert (solution.pickup_time, solution.dropoff_time) == ([4], [7])
    assert solution.sequences == [[(0, "pickup"), (0, "dropoff")]]
    assert (solution.mean_wait, solution.mean_in_vehicle, solution.mean_service_time) == (0.0, 3.0, 3.0)
    assert solution.route_distance == 2 + 3 + 5


def test_open_routes_skip_the_return_leg():
    requests = [GridRequest((5, 7), (5, 9)), GridRequest((6, 9), (9, 9), release_time=3)]
    closed = solve_grid_darp(requests, [(5, 5)], 2)
    opened = solve_grid_darp(requests, [(5, 5)], 2, open_routes=True)
    assert opened.route_distance == 2 + 2 + 1 + 3
    assert closed.route_distance == opened.route_distance + manhattan((9, 9), (5, 5))
    assert_consistent(opened, [(5, 5)], open_routes=True)


def test_each_vehicle_serves_its_own_corner():
    requests = [GridRequest((0, 1), (1, 0)), GridRequest((9, 8), (8, 9)), GridRequest((1, 1), (0, 0))]
    starts = [(0, 0), (9, 9)]
    solution = solve_grid_darp(requests, starts, 3)
    assert solution.vehicle == [0, 1, 0]
    assert_consistent(solution, starts)


def test_wait_and_ride_limits_are_kept():
    # Unconstrained, one vehicle would carry the first passenger past the second pickup; the ride
    # limit forces the direct trip.
    requests = [GridRequest((5, 6), (5, 0), max_ride=6), GridRequest((5, 3), (5, 9), max_wait=20)]
    solution = solve_grid_darp(requests, [(5, 5)], 2, objective="service_time")
    assert solution.in_vehicle[0] <= 6 and solution.waits[1] <= 20
    assert_consistent(solution, [(5, 5)])


def test_service_time_objective_beats_distance_on_passenger_time():
    requests, _ = published_episodes()[0]
    by_distance = solve_grid_darp(requests, [(5, 5)], 6)
    by_service = solve_grid_darp(requests, [(5, 5)], 6, objective="service_time")
    assert by_service.mean_service_time < by_distance.mean_service_time
    assert by_service.route_distance >= by_distance.route_distance


def test_makespan_objective_finishes_earliest():
    requests, _ = published_episodes()[0]
    by_distance = solve_grid_darp(requests, [(5, 5)], 6, open_routes=True)
    by_makespan = solve_grid_darp(requests, [(5, 5)], 6, open_routes=True, objective="makespan")
    assert max(by_makespan.dropoff_time) <= max(by_distance.dropoff_time)
    # A lower bound: the last request cannot be dropped before its release plus its trip.
    assert max(by_makespan.dropoff_time) >= max(r.release_time + r.trip_distance for r in requests)


def test_unreachable_pickup_is_infeasible():
    with pytest.raises(DarpSolveError, match="infeasible"):
        solve_grid_darp([GridRequest((0, 0), (1, 1), max_wait=3)], [(5, 5)], 1)


def test_no_requests_is_a_valid_demand_every_vehicle_stays():
    # an episode without requests (a low Poisson rate, an empty scenario) is one the evaluator solves
    for open_routes in (False, True):
        solution = solve_grid_darp([], [(5, 5), (2, 2)], 4, objective="service_time", open_routes=open_routes)
        assert (solution.sequences, solution.route_distance, solution.pickup_time) == ([[], []], 0, [])
    assert paper_darp([]).route_distance == 0  # its horizon took max() of no release time


def random_requests(n: int, seed: int, horizon: int = 40) -> list[GridRequest]:
    rng = random.Random(seed)

    def cell() -> tuple[int, int]:
        return rng.randrange(10), rng.randrange(10)

    return [GridRequest(cell(), cell(), rng.randrange(horizon)) for _ in range(n)]


def schedule(solution):
    return solution.pickup_time, solution.dropoff_time, solution.vehicle, solution.sequences


def test_paper_darp_is_deterministic():
    # Many tours share the minimal distance; a time-limited search returned a different one (and so
    # different W and IV) in about half of the episodes.
    for requests, _ in published_episodes():
        assert schedule(paper_darp(requests)) == schedule(paper_darp(requests))


@pytest.mark.parametrize(("objective", "open_routes"), [("distance", False), ("service_time", True)])
def test_fleet_solve_is_deterministic(objective, open_routes):
    requests, starts = random_requests(12, seed=5), [(0, 0), (9, 9), (5, 5)]
    config = DarpSolverConfig(lns_iterations=20, scale=1)
    solutions = [
        solve_grid_darp(requests, starts, 3, objective=objective, open_routes=open_routes, config=config)
        for _ in range(2)
    ]
    assert schedule(solutions[0]) == schedule(solutions[1])
    assert_consistent(solutions[0], starts, open_routes=open_routes)
    if objective == "service_time":  # passengers are served sooner by several shuttles at once
        assert len(set(solutions[0].vehicle)) > 1


def test_time_limit_is_an_optional_safety_net():
    assert DarpSolverConfig().time_limit_s is None  # off by default: the budget is a step count
    requests, distance = published_episodes()[0]
    capped = DarpSolverConfig(lns_iterations=10**6, time_limit_s=0.3, scale=1)
    assert paper_darp(requests, capped).route_distance == distance


def test_rolling_replanner_is_deterministic():
    from masp.envs.shuttle import ShuttleParallelEnv
    from masp.eval.methods import ONLINE
    from masp.eval.runner import Episode, run_online

    make, env_overrides = ONLINE["rolling_ortools"]
    env = ShuttleParallelEnv(
        preset="paper", n_shuttles=2, start_cells=[(2, 2), (7, 7)], start_headings=["north", "north"], **env_overrides
    )
    from masp.eval.runner import WALL_TIME_COLUMNS

    runs = [run_online(env, make({}), Episode(0, seed=3)) for _ in range(2)]
    runs = [{key: value for key, value in run.items() if key not in WALL_TIME_COLUMNS} for run in runs]
    assert runs[0] == runs[1] and runs[0]["served"] == runs[0]["requests"]


def test_solution_limit_bounds_a_large_fleet_solve_deterministically():
    # Without it, greedy descent alone runs to a local optimum: ~100 s on a 59-request, 4-shuttle demand.
    requests, starts = random_requests(30, seed=2, horizon=60), [(2, 2), (7, 2), (2, 7), (7, 7)]
    config = DarpSolverConfig(lns_iterations=3, solution_limit=10, scale=1)
    solutions = [
        solve_grid_darp(requests, starts, 4, objective="service_time", open_routes=True, config=config)
        for _ in range(2)
    ]
    assert schedule(solutions[0]) == schedule(solutions[1])
    assert_consistent(solutions[0], starts, open_routes=True)
