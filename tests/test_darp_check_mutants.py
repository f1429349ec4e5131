"""The DARP checker's schedule and messages on small instances worked out by hand (docs/mutation.md): the
eight-step schedule's service times exactly, each limit at its boundary, and every refusal's whole message."""

from __future__ import annotations

import dataclasses
import itertools
import json
import re
from pathlib import Path

import numpy as np
import pytest

from masp.algos.darp import check_routes, read_instance
from masp.algos.darp.check import route_schedule
from masp.data import data_path


def instance(tmp_path: Path, nodes: list[str], *, vehicles=2, duration=480, capacity=2, ride=1000):
    """Two requests: nodes 1, 2 are the pickups, 3, 4 their drop-offs, 0 and 5 the depots."""
    path = tmp_path / "toy.txt"
    path.write_text("\n".join([f"{vehicles} 2 {duration} {capacity} {ride}", *nodes]) + "\n")
    return read_instance(path)


# id x y service load window; the drop-off of request 1 opens at 100, the start depot closes at 10
LATE = [
    "0 0 0 0 0 0 10",
    "1 1 0 1 1 0 1440",
    "2 0 5 1 1 0 1440",
    "3 2 0 1 -1 100 105",
    "4 0 6 1 -1 0 1440",
    "5 0 0 0 0 0 480",
]
# both pickups open at 50, the drop-off of request 1 closes at 60, the start depot opens at 2
OPEN = [
    "0 0 0 0 0 2 480",
    "1 1 0 1 1 50 1440",
    "2 0 5 1 1 50 1440",
    "3 2 0 1 -1 0 60",
    "4 0 6 1 -1 0 1440",
    "5 0 0 0 0 0 480",
]
# nodes on a line at x = 1..4 (pickup 1, pickup 2, drop-off 1, drop-off 2)
LINE = ["0 0 0 0 0 0 10", "1 1 0 1 1 0 50", "2 2 0 1 1 0 1440", "3 3 0 1 -1 0 1440", "4 4 0 1 -1 100 1440"]
LINE_END = "5 0 0 0 0 0 480"


def late(tmp_path, **kwargs):
    return instance(tmp_path, LATE, **kwargs)


def schedule(inst, route):
    return route_schedule(inst, [inst.start_depot, *route, inst.end_depot]).tolist()


def refuses(inst, routes, message):
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        check_routes(inst, routes)


def test_the_vehicle_leaves_as_late_as_the_depot_allows_and_the_pickup_waits_instead(tmp_path):
    inst = late(tmp_path)
    # leave at 10 (the depot closes), then delay the pickup from 11 to 98: the passenger rides 1, not 88
    assert schedule(inst, [1, 3]) == [10.0, 98.0, 100.0, 103.0]
    assert schedule(inst, [2, 4]) == [0.0, 5.0, 7.0, 14.0]
    assert check_routes(inst, [[1, 3], [2, 4]]) == pytest.approx(16)


def test_the_departure_is_delayed_by_the_waiting_and_bounded_by_the_slack(tmp_path):
    inst = instance(tmp_path, OPEN)
    # request 1: 47 waiting to absorb, the slack (55) allows it all; leaving later would break nothing
    assert schedule(inst, [1, 3]) == [49.0, 50.0, 52.0, 55.0]
    # request 2: the depot opens at 2, 43 waiting at the pickup: leave at 45
    assert schedule(inst, [2, 4]) == [45.0, 50.0, 52.0, 59.0]


def test_delaying_a_pickup_moves_the_stops_after_it(tmp_path):
    nodes = ["0 0 0 0 0 0 10", "1 1 0 1 1 0 1440", "2 3 0 1 1 100 1440", "3 2 0 1 -1 0 1440", "4 4 0 1 -1 0 1440"]
    inst = instance(tmp_path, [*nodes, LINE_END])
    # path 0, 1, 3, 2, 4, 5: pickup 2 opens at 100; pickup 1 is delayed 85 and its drop-off follows
    assert schedule(inst, [1, 3, 2, 4]) == [10.0, 96.0, 98.0, 100.0, 102.0, 107.0]


def test_a_pickup_is_delayed_only_as_far_as_the_ride_before_it_allows(tmp_path):
    inst = instance(tmp_path, [*LINE, LINE_END], ride=30)
    # pickup 1 is held by its window (50); pickup 2 could wait 44 but request 1's ride (3 of 30) allows 27
    assert schedule(inst, [1, 2, 3, 4]) == [10.0, 50.0, 79.0, 81.0, 100.0, 105.0]
    assert check_routes(inst, [[1, 2, 3, 4], []]) == pytest.approx(1 + 1 + 1 + 1 + 4)  # request 1 rides 30 of 30


@pytest.mark.parametrize("name", ["a2-16", "a2-20", "b2-16"])
def test_a_schedule_serves_each_stop_on_arrival_or_when_it_opens(name):
    """Each drop-off and the end depot are served at max(arrival, opening); a pickup no earlier."""
    inst = read_instance(data_path(f"darp/instances/{name}.txt"))  # shipped: a missing file fails
    routes = json.loads(data_path(f"darp/optimal_routes/{name}.json").read_text())["routes"]
    for route in routes:
        nodes = [inst.start_depot, *route, inst.end_depot]
        begin = route_schedule(inst, nodes)
        for k, (u, v) in enumerate(itertools.pairwise(nodes), start=1):
            arrival = begin[k - 1] + inst.service_time[u] + inst.distance[u, v]
            earliest = max(inst.tw_start[v], arrival)
            if inst.is_pickup(v):
                assert begin[k] >= earliest - 1e-9
            else:
                assert begin[k] == pytest.approx(earliest)


def test_an_empty_route_before_others_is_skipped(tmp_path):
    assert check_routes(late(tmp_path), [[], [1, 3], [2, 4]]) == pytest.approx(16)


def test_limits_are_inclusive(tmp_path):
    # capacity 1 holds one passenger at a time; the route duration 93 (10 -> 103) fits a limit of 93
    assert check_routes(late(tmp_path, capacity=1, duration=93), [[1, 3], [2, 4]]) == pytest.approx(16)
    # both on board at once, capacity 2: full, not over
    assert check_routes(late(tmp_path, capacity=2), [[], [2, 1, 3, 4]]) > 0


def test_route_duration_over_the_limit_names_it(tmp_path):
    refuses(late(tmp_path, duration=92), [[1, 3], [2, 4]], "route duration exceeded on vehicle 0: 93.000000 > 92")


def test_capacity_excess_names_vehicle_node_and_load(tmp_path):
    refuses(late(tmp_path, capacity=1), [[], [1, 2, 3, 4]], "capacity exceeded on vehicle 1 at node 2: load 2 > 1")


def test_time_window_violation_names_vehicle_node_and_times(tmp_path):
    inst = late(tmp_path)
    tw_end = inst.tw_end.copy()
    tw_end[4] = 6
    refuses(
        dataclasses.replace(inst, tw_end=tw_end),
        [[1, 3], [2, 4]],
        "time window violated on vehicle 1 at node 4: service starts at 7.000000, window [0, 6]",
    )


def test_ride_time_excess_names_vehicle_and_request(tmp_path):
    inst = late(tmp_path)  # request 2 rides 1 (5 -> 7, one unit of service)
    refuses(
        dataclasses.replace(inst, max_ride_time=0.5),
        [[2, 4], [1, 3]],
        "ride time exceeded on vehicle 0 for request 2: 1.000000 > 0.5",
    )


@pytest.mark.parametrize(
    ("routes", "message"),
    [
        ([[1, 3], [2, 4, 9]], "unknown node 9 on vehicle 1 (pickups and drop-offs are 1..4)"),
        ([[2, 1, 3], [1, 4]], "node 1 served twice (vehicles 0 and 1)"),
        ([[1, 3], [2]], "request 2 (nodes 2->4) not served"),
        ([[1, 3]], "request 2 (nodes 2->4) not served"),
        ([[1, 3], [2], [4]], "too many vehicles: 3 non-empty routes, at most 2"),
        ([[1, 2], [3, 4]], "request 1 (nodes 1->3): pickup on vehicle 0, drop-off on another vehicle 1"),
        ([[3, 1], [2, 4]], "request 1 (nodes 1->3): pickup after drop-off on vehicle 0"),
    ],
)
def test_assignment_errors_say_exactly_what_is_wrong(tmp_path, routes, message):
    refuses(late(tmp_path, vehicles=2), routes, message)


def test_schedule_is_a_float_array_of_the_path(tmp_path):
    begin = route_schedule(late(tmp_path), [0, 1, 3, 5])
    assert isinstance(begin, np.ndarray) and begin.shape == (4,)


def test_a_limit_holds_with_its_tolerance(tmp_path):
    """Each limit is checked with EPS (1e-6) of slack for rounding: a value at limit + EPS is accepted."""
    eps = 1e-6
    routes = [[1, 3], [2, 4]]
    assert check_routes(late(tmp_path, duration=93 - eps), routes) == pytest.approx(16)  # vehicle 0: 10 -> 103
    inst = late(tmp_path)
    assert check_routes(dataclasses.replace(inst, max_ride_time=1 - eps), routes) == pytest.approx(16)  # rides of 1
    tw_end = inst.tw_end.copy()
    tw_end[4] = 7 - eps  # node 4 is served at 7
    assert check_routes(dataclasses.replace(inst, tw_end=tw_end), routes) == pytest.approx(16)
