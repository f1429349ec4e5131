"""Cordeau DARP instances: reader, route checker and the OR-Tools solver."""

from __future__ import annotations

import dataclasses
import json
import math
import random
from pathlib import Path

import numpy as np
import pytest

from masp.algos.darp import (
    DarpSolveError,
    DarpSolverConfig,
    check_routes,
    read_instance,
    solve_darp,
    solve_instance,
)
from masp.algos.darp.problem import problem_from_instance
from masp.algos.darp.solver import _related_requests
from masp.data import data_path

DATA = data_path("darp")
OPTIMA = sorted(data_path("darp/optimal_routes").glob("*.json"))


def instance_path(name: str) -> Path:
    """A shipped instance: the 'a'/'b' files end in .txt, the pr ones have no suffix."""
    path = DATA / "instances" / f"{name}.txt"
    return path if path.exists() else data_path(f"darp/instances/{name}")


def load_optimum(name: str) -> tuple[object, list[list[int]], float]:
    data = json.loads(data_path(f"darp/optimal_routes/{name}.json").read_text())
    return read_instance(instance_path(name)), data["routes"], data["obj"]


def write_instance(tmp_path: Path, header: str, nodes: list[str], name: str = "toy.txt") -> Path:
    path = tmp_path / name
    path.write_text("\n".join([header, *nodes]) + "\n")
    return path


# A two-request toy instance: depots at the origin, pickups at x = 1 and y = 5, drop-offs next to them.
TOY_NODES = [
    "0 0 0 0 0 0 480",
    "1 1 0 1 1 0 1440",
    "2 0 5 1 1 0 1440",
    "3 2 0 1 -1 0 1440",
    "4 0 6 1 -1 0 1440",
    "5 0 0 0 0 0 480",
]


def toy(tmp_path: Path, *, vehicles=2, duration=480, capacity=2, ride=10, nodes=TOY_NODES):
    return read_instance(write_instance(tmp_path, f"{vehicles} 2 {duration} {capacity} {ride}", nodes))


# ---------------------------------------------------------------- reader


def test_reads_cordeau_layout():
    instance = read_instance(instance_path("a2-16"))
    assert (instance.n_vehicles, instance.n_requests, instance.capacity) == (2, 16, 3)
    assert instance.max_route_duration == 480 and instance.max_ride_time == 30
    assert instance.n_nodes == 34 and instance.end_depot == 33
    assert instance.load[instance.pickup(0)] == 1 and instance.load[instance.dropoff(0)] == -1
    assert instance.service_time[1] == 3 and instance.tw_end[0] == 480
    assert instance.distance[1, 2] == pytest.approx(math.dist(instance.coords[1], instance.coords[2]))


def test_reads_pr_layout_without_end_depot():
    instance = read_instance(instance_path("pr01"))
    assert (instance.n_vehicles, instance.n_requests, instance.n_nodes) == (3, 24, 49)
    assert instance.end_depot == instance.start_depot == 0
    assert instance.max_ride_time == 90 and set(instance.service_time[1:]) == {10}


@pytest.mark.parametrize(
    ("header", "nodes", "message"),
    [
        ("2 2 480 2", TOY_NODES, "line 1: 4 fields, expected 5"),
        ("2 2 480 2 ten", TOY_NODES, "line 1: max_ride_time 'ten' is not a number"),
        ("2 2 480 2 10", TOY_NODES[:-1], "5 node lines, expected 6"),
        ("2 2 480 2 10", [*TOY_NODES[:3], "3 2 0 1 -1 0", *TOY_NODES[4:]], "line 5: 6 fields"),
        ("2 2 480 2 10", [*TOY_NODES[:3], "3 2 0 1 -2 0 1440", *TOY_NODES[4:]], "line 5: load mismatch"),
        ("2 2 480 2 10", [*TOY_NODES[:3], "7 2 0 1 -1 0 1440", *TOY_NODES[4:]], "line 5: node id 7"),
    ],
)
def test_malformed_file_names_file_line_and_problem(tmp_path, header, nodes, message):
    path = write_instance(tmp_path, header, nodes, name="broken.txt")
    with pytest.raises(ValueError, match=r"broken\.txt") as error:
        read_instance(path)
    assert message in str(error.value)


# ---------------------------------------------------------------- checker


@pytest.mark.parametrize("path", OPTIMA, ids=lambda p: p.stem)
def test_checker_accepts_every_proven_optimum(path):
    instance, routes, obj = load_optimum(path.stem)
    assert check_routes(instance, routes) == pytest.approx(obj, abs=1e-6)


def test_checker_lets_vehicles_leave_late(tmp_path):
    # The drop-off window opens at 100: leaving at 0 would keep the passenger on board for ~97.
    nodes = [*TOY_NODES[:3], "3 2 0 1 -1 100 105", *TOY_NODES[4:]]
    instance = toy(tmp_path, nodes=nodes)
    assert check_routes(instance, [[1, 3], [2, 4]]) == pytest.approx(1 + 1 + 2 + 5 + 1 + 6)


def test_rejects_pickup_after_dropoff():
    instance, routes, _ = load_optimum("a2-16")
    route = list(routes[0])
    pickup = route[0]
    dropoff = pickup + instance.n_requests
    i, j = route.index(pickup), route.index(dropoff)
    route[i], route[j] = route[j], route[i]
    with pytest.raises(ValueError, match=f"request {pickup} .*pickup after drop-off"):
        check_routes(instance, [route, *routes[1:]])


def test_rejects_capacity_excess():
    instance, routes, _ = load_optimum("a2-16")
    with pytest.raises(ValueError, match=r"capacity exceeded .* load 2 > 1"):
        check_routes(dataclasses.replace(instance, capacity=1), routes)


def test_rejects_ride_time_excess():
    instance, routes, _ = load_optimum("a2-16")
    with pytest.raises(ValueError, match="ride time exceeded"):
        check_routes(dataclasses.replace(instance, max_ride_time=instance.max_ride_time / 2), routes)


def test_rejects_broken_time_window():
    instance, routes, _ = load_optimum("a2-16")
    node = next(n for n in routes[1] if instance.tw_start[n] == 0)  # served after some travel, so at t > 0
    tw_end = instance.tw_end.copy()
    tw_end[node] = 0
    with pytest.raises(ValueError, match=f"time window violated on vehicle 1 at node {node}"):
        check_routes(dataclasses.replace(instance, tw_end=tw_end), routes)


def test_rejects_route_duration_excess(tmp_path):
    with pytest.raises(ValueError, match="route duration exceeded on vehicle 0"):
        check_routes(toy(tmp_path, duration=10), [[1, 3, 2, 4], []])


def test_rejects_long_ride_that_waiting_cannot_fix(tmp_path):
    with pytest.raises(ValueError, match="ride time exceeded on vehicle 0 for request 1"):
        check_routes(toy(tmp_path), [[1, 2, 4, 3], []])


@pytest.mark.parametrize(
    ("routes", "message"),
    [
        ([[1, 3]], "request 2 .* not served"),
        ([[1, 3, 1], [2, 4]], "node 1 served twice"),
        ([[1, 2], [3, 4]], "pickup on vehicle 0, drop-off on another vehicle 1"),
        ([[1, 3], [2, 4, 9]], "unknown node 9"),
        ([[1, 3], [2], [4]], "too many vehicles: 3"),
    ],
)
def test_rejects_assignment_errors(tmp_path, routes, message):
    with pytest.raises(ValueError, match=message):
        check_routes(toy(tmp_path), routes)


def test_empty_routes_are_not_vehicles_in_use(tmp_path):
    assert check_routes(toy(tmp_path), [[1, 3], [], [2, 4]]) == pytest.approx(16)


# ---------------------------------------------------------------- solver


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match=r"darp\.first_solution_strategy must be one of .*got 'CHEAPEST'"):
        DarpSolverConfig(first_solution_strategy="CHEAPEST")
    with pytest.raises(ValueError, match=r"darp\.local_search_metaheuristic must be one of .*got 'ANNEALING'"):
        DarpSolverConfig(local_search_metaheuristic="ANNEALING")
    with pytest.raises(ValueError, match=r"darp\.time_limit_s must be None or a finite number > 0, got 0"):
        DarpSolverConfig(time_limit_s=0)
    with pytest.raises(ValueError, match=r"darp\.lns_iterations must be an integer >= 0, got 2\.5"):
        DarpSolverConfig(lns_iterations=2.5)
    with pytest.raises(ValueError, match="lns=False with GUIDED_LOCAL_SEARCH searches forever"):
        DarpSolverConfig(lns=False)
    with pytest.raises(ValueError, match=r"darp\.scale must be an integer >= 1, got 0\.5"):
        DarpSolverConfig(scale=0.5)
    with pytest.raises(ValueError, match=r"darp\.objective must be one of .*got 'time'"):
        DarpSolverConfig(objective="time")
    with pytest.raises(ValueError, match=r"darp\.restarts must be an integer in \[1, 3\], got 4"):
        DarpSolverConfig(restarts=4)


def test_solves_a2_16_near_optimum():
    instance = read_instance(instance_path("a2-16"))
    solution = solve_instance(instance, DarpSolverConfig(lns_iterations=60))
    assert solution.feasible and solution.served == 16
    assert check_routes(instance, solution.routes) == pytest.approx(solution.cost)
    assert solution.cost <= 294.25 * 1.01
    # The solver's own schedule (not only the checker's) keeps every window and ride limit.
    for request in range(instance.n_requests):
        p, d = instance.pickup(request), instance.dropoff(request)
        assert solution.begin[d] - solution.begin[p] - instance.service_time[p] <= instance.max_ride_time + 1e-9
        for node in (p, d):
            assert instance.tw_start[node] <= solution.begin[node] <= instance.tw_end[node]


def test_solver_schedule_respects_the_instance(tmp_path):
    instance = toy(tmp_path, nodes=[*TOY_NODES[:3], "3 2 0 1 -1 100 105", *TOY_NODES[4:]])
    solution = solve_instance(instance, DarpSolverConfig(lns_iterations=10))
    begin = solution.begin
    for request in range(2):
        p, d = instance.pickup(request), instance.dropoff(request)
        assert begin[d] - begin[p] - instance.service_time[p] <= instance.max_ride_time + 1e-9
        assert instance.tw_start[d] <= begin[d] <= instance.tw_end[d]


def test_infeasible_window_is_reported(tmp_path):
    # The drop-off must start before the vehicle can possibly get there.
    instance = toy(tmp_path, nodes=[*TOY_NODES[:3], "3 2 0 1 -1 0 2", *TOY_NODES[4:]])
    with pytest.raises(DarpSolveError, match="infeasible"):
        solve_instance(instance, DarpSolverConfig(lns_iterations=10))


def test_unservable_request_is_reported_not_hidden(tmp_path):
    # One vehicle, both pickups due at exactly t = 10 five units apart: only one can be served.
    nodes = [
        "0 0 0 0 0 0 480",
        "1 1 0 0 1 10 10",
        "2 0 5 0 1 10 10",
        "3 2 0 0 -1 0 1440",
        "4 0 6 0 -1 0 1440",
        "5 0 0 0 0 0 480",
    ]
    instance = toy(tmp_path, vehicles=1, nodes=nodes)
    solution = solve_darp(problem_from_instance(instance), DarpSolverConfig(lns_iterations=10))
    assert not solution.feasible and len(solution.dropped) == 1 and "dropped 1 request" in solution.status
    assert solution.served == 1


def test_metaheuristic_search_without_lns():
    instance = read_instance(instance_path("a2-16"))
    solution = solve_instance(instance, DarpSolverConfig(lns=False, solution_limit=200))
    assert solution.feasible and check_routes(instance, solution.routes) == pytest.approx(solution.cost)


def test_lns_removes_distinct_requests_related_to_a_random_seed():
    # Request i is related to j by |i - j|: the removed set clusters around its seed (six requests
    # drawn uniformly from 50 span about 36).
    related = np.abs(np.subtract.outer(np.arange(50), np.arange(50))).astype(float)
    draws = [_related_requests(related, 6, random.Random(seed)) for seed in range(20)]
    assert all(len(removed) == 6 and removed <= set(range(50)) for removed in draws)
    assert np.mean([max(removed) - min(removed) for removed in draws]) < 28
    assert _related_requests(related, 6, random.Random(3)) == draws[3]


def test_problem_rejects_inconsistent_arrays():
    problem = problem_from_instance(read_instance(instance_path("a2-16")))
    with pytest.raises(ValueError, match="max_ride has 3 entries, expected 16 requests"):
        dataclasses.replace(problem, max_ride=np.ones(3))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["a4-24", "a5-40", "b2-16"])
def test_medium_instances_within_two_percent(name):
    instance = read_instance(instance_path(name))
    bks = {"a4-24": 375.02, "a5-40": 498.41, "b2-16": 309.41}[name]
    solution = solve_instance(instance, DarpSolverConfig(lns_iterations=100))
    assert solution.feasible and solution.cost <= bks * 1.02


def test_identical_calls_give_identical_solutions():
    # Two vehicles, 16 requests: enough ties and LNS steps for a time-limited search to differ.
    instance = read_instance(instance_path("a2-16"))
    config = DarpSolverConfig(lns_iterations=40)
    first, second = solve_instance(instance, config), solve_instance(instance, config)
    assert first.routes == second.routes and first.begin == second.begin
    assert (first.departure, first.finish, first.cost) == (second.departure, second.finish, second.cost)


def test_metaheuristic_with_a_solution_limit_is_deterministic():
    instance = read_instance(instance_path("a2-16"))
    config = DarpSolverConfig(lns=False, solution_limit=100)
    first, second = solve_instance(instance, config), solve_instance(instance, config)
    assert first.routes == second.routes and first.begin == second.begin


def test_lns_iterations_are_the_budget():
    # A larger budget can only keep or improve the best solution, since the first steps are the same.
    instance = read_instance(instance_path("a3-24"))
    costs = [solve_instance(instance, DarpSolverConfig(lns_iterations=n)).cost for n in (0, 5, 40)]
    assert costs[0] >= costs[1] >= costs[2] and costs[0] > costs[2]


def test_time_limit_remains_a_safety_net():
    instance = read_instance(instance_path("a3-24"))
    solution = solve_instance(instance, DarpSolverConfig(lns_iterations=10**6, time_limit_s=0.5))
    assert solution.feasible and solution.wall_time_s < 5
