"""Feasibility check and cost of a DARP route set on a Cordeau instance.

The schedule of each route follows the eight-step scheme of Cordeau & Laporte (2003): leave the
depot as late as the forward time slack allows without lengthening the route, then delay each
pickup by its own forward slack to shorten ride times. A naive "leave at 0, serve as early as
possible" schedule wrongly rejects many feasible optima because passengers then wait on board.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from masp.algos.darp.instance import DarpInstance

EPS = 1e-6


def check_routes(instance: DarpInstance, routes: Sequence[Sequence[int]]) -> float:
    """Return the total Euclidean distance of ``routes`` or raise ValueError naming the violation.

    ``routes`` holds one list of node ids per vehicle, depots left out (empty lists allowed).
    """
    routes = _as_routes(routes)
    _check_assignment(instance, routes)
    total = 0.0
    for vehicle, route in enumerate(routes):
        if not route:
            continue
        path = [instance.start_depot, *route, instance.end_depot]
        _check_capacity(instance, vehicle, path)
        begin = route_schedule(instance, path)
        _check_times(instance, vehicle, path, begin)
        total += float(sum(instance.distance[u, v] for u, v in itertools.pairwise(path)))
    return total


def route_schedule(instance: DarpInstance, path: Sequence[int]) -> np.ndarray:
    """Service start times B along ``path`` (depots included) by the eight-step scheme."""
    begin = np.empty(len(path))
    begin[0] = instance.tw_start[path[0]]
    _propagate(instance, path, begin, 1)
    # Steps 3-5: the latest departure that keeps every window and does not delay the route's end.
    begin[0] += min(_forward_slack(instance, path, begin, 0), _waiting(instance, path, begin, 1, len(path) - 1))
    _propagate(instance, path, begin, 1)
    # Step 7: delay each pickup by its slack; the waiting saved later shortens its ride time.
    for position in range(1, len(path) - 1):
        if instance.is_pickup(path[position]):
            begin[position] += min(
                _forward_slack(instance, path, begin, position),
                _waiting(instance, path, begin, position + 1, len(path) - 1),
            )
            _propagate(instance, path, begin, position + 1)
    return begin


def _propagate(instance: DarpInstance, path: Sequence[int], begin: np.ndarray, start: int) -> None:
    """Recompute B from position ``start`` on: serve on arrival, or wait for the window to open."""
    for k in range(start, len(path)):
        begin[k] = max(instance.tw_start[path[k]], _arrival(instance, path, begin, k))


def _arrival(instance: DarpInstance, path: Sequence[int], begin: np.ndarray, k: int) -> float:
    u, v = path[k - 1], path[k]
    return begin[k - 1] + instance.service_time[u] + instance.distance[u, v]


def _waiting(instance: DarpInstance, path: Sequence[int], begin: np.ndarray, first: int, stop: int) -> float:
    """Total waiting time W_p at positions first..stop-1."""
    return sum(begin[k] - _arrival(instance, path, begin, k) for k in range(first, stop))


def _forward_slack(instance: DarpInstance, path: Sequence[int], begin: np.ndarray, i: int) -> float:
    """Forward time slack F_i: how much B_i can grow without breaking a later window or ride time.

    Only rides whose pickup lies before ``i`` limit the slack: a ride picked up at or after ``i``
    is shifted at both ends.
    """
    pickup_position = {node: k for k, node in enumerate(path[:i]) if instance.is_pickup(node)}
    slack = np.inf
    waiting = 0.0
    for j in range(i, len(path)):
        node = path[j]
        if j > i:
            waiting += begin[j] - _arrival(instance, path, begin, j)
        room = instance.tw_end[node] - begin[j]
        if instance.is_dropoff(node):
            pickup_node = instance.pickup(instance.request_of(node))
            if pickup_node in pickup_position:
                k = pickup_position[pickup_node]
                ride = begin[j] - begin[k] - instance.service_time[pickup_node]
                room = min(room, instance.max_ride_time - ride)
        slack = min(slack, waiting + max(room, 0.0))
    return float(slack)


def _as_routes(routes: object) -> list[list[int]]:
    """``routes`` as lists of int node ids, or a ValueError saying what shape or id is wrong."""
    if not _is_sequence(routes):
        raise ValueError(
            f"routes must be a list of routes (one list of node ids per vehicle), got {type(routes).__name__}"
        )
    checked = []
    for vehicle, route in enumerate(routes):
        if not _is_sequence(route):
            raise ValueError(
                f"routes must be a list of routes (one list of node ids per vehicle), but entry "
                f"{vehicle} is {route!r} ({type(route).__name__}); wrap a single route as [route]"
            )
        for node in route:
            if isinstance(node, bool) or not isinstance(node, int | np.integer):
                raise ValueError(
                    f"node id {node!r} on vehicle {vehicle} is a {type(node).__name__}, expected an integer"
                )
        checked.append([int(node) for node in route])
    return checked


def _is_sequence(value: object) -> bool:
    return isinstance(value, Sequence | np.ndarray) and not isinstance(value, str | bytes)


def _check_assignment(instance: DarpInstance, routes: list[list[int]]) -> None:
    used = [route for route in routes if route]
    if len(used) > instance.n_vehicles:
        raise ValueError(f"too many vehicles: {len(used)} non-empty routes, at most {instance.n_vehicles}")
    where: dict[int, tuple[int, int]] = {}
    for vehicle, route in enumerate(routes):
        for position, node in enumerate(route):
            if not (instance.is_pickup(node) or instance.is_dropoff(node)):
                raise ValueError(
                    f"unknown node {node} on vehicle {vehicle} (pickups and drop-offs are 1..{2 * instance.n_requests})"
                )
            if node in where:
                raise ValueError(f"node {node} served twice (vehicles {where[node][0]} and {vehicle})")
            where[node] = (vehicle, position)
    for request in range(instance.n_requests):
        pickup, dropoff = instance.pickup(request), instance.dropoff(request)
        label = f"request {request + 1} (nodes {pickup}->{dropoff})"
        if pickup not in where or dropoff not in where:
            raise ValueError(f"{label} not served")
        (v_pick, k_pick), (v_drop, k_drop) = where[pickup], where[dropoff]
        if v_pick != v_drop:
            raise ValueError(f"{label}: pickup on vehicle {v_pick}, drop-off on another vehicle {v_drop}")
        if k_pick > k_drop:
            raise ValueError(f"{label}: pickup after drop-off on vehicle {v_pick}")


def _check_capacity(instance: DarpInstance, vehicle: int, path: list[int]) -> None:
    on_board = np.cumsum(instance.load[path])
    over = np.flatnonzero(on_board > instance.capacity)
    if over.size:
        k = int(over[0])
        raise ValueError(
            f"capacity exceeded on vehicle {vehicle} at node {path[k]}: load {on_board[k]} > {instance.capacity}"
        )


def _check_times(instance: DarpInstance, vehicle: int, path: list[int], begin: np.ndarray) -> None:
    for k, node in enumerate(path):
        if not instance.tw_start[node] - EPS <= begin[k] <= instance.tw_end[node] + EPS:
            raise ValueError(
                f"time window violated on vehicle {vehicle} at node {node}: service starts at "
                f"{begin[k]:.6f}, window [{instance.tw_start[node]:g}, {instance.tw_end[node]:g}]"
            )
    position = {node: k for k, node in enumerate(path)}
    for node in path[1:-1]:
        if instance.is_pickup(node):
            dropoff = instance.dropoff(instance.request_of(node))
            ride = begin[position[dropoff]] - begin[position[node]] - instance.service_time[node]
            if ride > instance.max_ride_time + EPS:
                raise ValueError(
                    f"ride time exceeded on vehicle {vehicle} for request "
                    f"{instance.request_of(node) + 1}: {ride:.6f} > {instance.max_ride_time:g}"
                )
    duration = begin[-1] - begin[0]
    if duration > instance.max_route_duration + EPS:
        raise ValueError(
            f"route duration exceeded on vehicle {vehicle}: {duration:.6f} > {instance.max_route_duration:g}"
        )
