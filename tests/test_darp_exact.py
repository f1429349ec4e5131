"""Tests of the exact single-vehicle DARP solver against a brute-force enumerator and hand-made cases."""

from __future__ import annotations

import random

import pytest

from masp.algos.darp.exact import MAX_REQUESTS, OBJECTIVES, ExactSolution, InfeasibleError, solve_exact
from masp.algos.darp.requests import GridRequest, manhattan

# -- an independent reference: every visit sequence, each scheduled by its least feasible schedule --


def _sequences(n: int, capacity: int):
    """Every pickup/drop-off order with pickup before drop-off and at most ``capacity`` on board."""

    def extend(prefix, waiting, onboard):
        if not waiting and not onboard:
            yield list(prefix)
            return
        for j in sorted(waiting):
            if len(onboard) < capacity:
                yield from extend(prefix + [(j, "pickup")], waiting - {j}, onboard | {j})
        for j in sorted(onboard):
            yield from extend(prefix + [(j, "dropoff")], waiting, onboard - {j})

    yield from extend([], frozenset(range(n)), frozenset())


def _least_schedule(sequence, requests, start, start_time):
    """Earliest times for ``sequence``, or None if infeasible.

    Starts from pickups at their releases and, while a ride is too long, raises that pickup's lower
    bound to drop-off - max_ride (waiting before the pickup). Every raise is implied by the
    constraints, so a fixed point is the least feasible schedule; a time past the longest-path bound
    means there is none.
    """
    legs = sum(manhattan(a, b) for a, b in zip(*_cells(sequence, requests, start)))
    horizon = max([start_time] + [r.release_time for r in requests]) + legs
    lower = [r.release_time for r in requests]
    while True:
        pickup, dropoff = _forward_pass(sequence, requests, start, start_time, lower)
        if max(dropoff) > horizon:
            return None
        for j, r in enumerate(requests):
            if r.max_wait is not None and pickup[j] > r.release_time + r.max_wait:
                return None  # times only grow from here on
        late = [j for j, r in enumerate(requests) if r.max_ride is not None and dropoff[j] - pickup[j] > r.max_ride]
        if not late:
            return pickup, dropoff
        for j in late:
            lower[j] = dropoff[j] - requests[j].max_ride


def _cells(sequence, requests, start):
    visited = [requests[j].origin if kind == "pickup" else requests[j].destination for j, kind in sequence]
    return [start] + visited[:-1], visited


def _forward_pass(sequence, requests, start, start_time, lower):
    pickup, dropoff = [0] * len(requests), [0] * len(requests)
    time, here = start_time, start
    for (j, kind), cell in zip(sequence, _cells(sequence, requests, start)[1]):
        time += manhattan(here, cell)
        here = cell
        if kind == "pickup":
            time = max(time, lower[j])
            pickup[j] = time
        else:
            dropoff[j] = time
    return pickup, dropoff


def _value(objective, requests, sequence, pickup, dropoff, start, start_time, return_to_start):
    distance = sum(manhattan(a, b) for a, b in zip(*_cells(sequence, requests, start)))
    end = max(dropoff, default=start_time)
    if return_to_start and sequence:
        last = requests[sequence[-1][0]].destination
        distance += manhattan(last, start)
        end += manhattan(last, start)
    return {
        "service_time": sum(d - r.release_time for d, r in zip(dropoff, requests)),
        "wait": sum(p - r.release_time for p, r in zip(pickup, requests)),
        "makespan": end,
        "distance": distance,
    }[objective]


def brute_force(requests, start, capacity, objective, return_to_start=False, start_time=0):
    """Optimal objective value by enumeration, or None when no schedule is feasible."""
    best = None
    for sequence in _sequences(len(requests), capacity):
        schedule = _least_schedule(sequence, requests, start, start_time)
        if schedule is not None:
            value = _value(objective, requests, sequence, *schedule, start, start_time, return_to_start)
            best = value if best is None else min(best, value)
    return best


# -- checking a returned solution on its own ------------------------------------------------------


def assert_valid(sol: ExactSolution, requests, start, capacity, return_to_start=False, start_time=0):
    """The schedule is drivable, honours every constraint, and its reported numbers add up."""
    n = len(requests)
    assert sorted(sol.sequence) == sorted([(j, "pickup") for j in range(n)] + [(j, "dropoff") for j in range(n)])
    onboard, time, here = set(), start_time, start
    for j, kind in sol.sequence:
        request = requests[j]
        cell, event_time = (
            (request.origin, sol.pickup_times[j]) if kind == "pickup" else (request.destination, sol.dropoff_times[j])
        )
        assert event_time >= time + manhattan(here, cell), "faster than one cell per step"
        time, here = event_time, cell
        if kind == "pickup":
            assert j not in onboard and event_time >= request.release_time
            onboard.add(j)
            assert len(onboard) <= capacity
        else:
            onboard.remove(j)  # raises if dropped before being picked up
    for j, request in enumerate(requests):
        if request.max_wait is not None:
            assert sol.pickup_times[j] - request.release_time <= request.max_wait
        if request.max_ride is not None:
            assert sol.dropoff_times[j] - sol.pickup_times[j] <= request.max_ride
    expected = _value(
        sol.objective,
        requests,
        sol.sequence,
        sol.pickup_times,
        sol.dropoff_times,
        start,
        start_time,
        return_to_start,
    )
    assert sol.value == expected
    assert sol.distance == _value("distance", *_args(requests, sol, start, start_time, return_to_start))
    assert sol.end_time == _value("makespan", *_args(requests, sol, start, start_time, return_to_start))


def _args(requests, sol, start, start_time, return_to_start):
    return requests, sol.sequence, sol.pickup_times, sol.dropoff_times, start, start_time, return_to_start


# -- random instances --------------------------------------------------------------------------------


def _random_cell(rng, size=6):
    return (rng.randrange(size), rng.randrange(size))


# Instance families: no time limits; random max_wait / max_ride; tight max_ride with spread releases,
# where waiting before a pickup is sometimes the only way (or the cheapest way) to meet a ride limit.
PLAIN = dict(wait_chance=0.0, ride_chance=0.0, release_span=13, ride_slack=8, size=6)
LIMITED = dict(wait_chance=0.5, ride_chance=0.5, release_span=13, ride_slack=8, size=6)
RIDE_TIGHT = dict(wait_chance=0.0, ride_chance=1.0, release_span=20, ride_slack=4, size=4)


def random_instance(rng: random.Random, n: int, wait_chance, ride_chance, release_span, ride_slack, size):
    requests = []
    for _ in range(n):
        origin = _random_cell(rng, size)
        destination = _random_cell(rng, size)
        while destination == origin:
            destination = _random_cell(rng, size)
        max_wait = rng.randrange(0, 16) if rng.random() < wait_chance else None
        max_ride = manhattan(origin, destination) + rng.randrange(0, ride_slack)
        max_ride = max_ride if rng.random() < ride_chance else None
        requests.append(GridRequest(origin, destination, rng.randrange(0, release_span), max_wait, max_ride))
    return requests


def _compare(rng, n, objective, family, max_capacity=3):
    """Solve one random instance both ways; return the solution (None when both find it infeasible)."""
    requests = random_instance(rng, n, **family)
    start, capacity = _random_cell(rng), rng.randint(1, max_capacity)
    return_to_start, start_time = rng.random() < 0.3, rng.randrange(0, 4)
    expected = brute_force(requests, start, capacity, objective, return_to_start, start_time)
    kwargs = dict(capacity=capacity, objective=objective, return_to_start=return_to_start, start_time=start_time)
    if expected is None:
        with pytest.raises(InfeasibleError):
            solve_exact(requests, start, **kwargs)
        return None
    sol = solve_exact(requests, start, **kwargs)
    assert sol.value == expected, (requests, start, kwargs)
    assert_valid(sol, requests, start, capacity, return_to_start, start_time)
    return sol, requests, start, start_time


def _waited_before_a_pickup(sol, requests, start, start_time) -> bool:
    """Whether some passenger was picked up later than both its release and the vehicle's arrival."""
    time, here = start_time, start
    for j, kind in sol.sequence:
        cell, event_time = (
            (requests[j].origin, sol.pickup_times[j])
            if kind == "pickup"
            else (requests[j].destination, sol.dropoff_times[j])
        )
        if kind == "pickup" and event_time > max(time + manhattan(here, cell), requests[j].release_time):
            return True
        time, here = event_time, cell
    return False


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_matches_brute_force_without_time_limits(objective):
    rng = random.Random(f"plain-{objective}")
    for _ in range(60):
        _compare(rng, rng.randint(1, 4), objective, PLAIN)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_matches_brute_force_with_max_wait_and_max_ride(objective):
    rng = random.Random(f"limited-{objective}")
    feasible = sum(_compare(rng, rng.randint(1, 4), objective, LIMITED) is not None for _ in range(80))
    assert 10 < feasible < 80  # both outcomes are exercised


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_matches_brute_force_when_pickups_must_wait(objective):
    rng = random.Random(f"ride-{objective}")
    solved = [_compare(rng, rng.randint(2, 4), objective, RIDE_TIGHT) for _ in range(60)]
    waited = [_waited_before_a_pickup(*found) for found in solved if found is not None]
    assert any(waited), "no instance exercised a delayed pickup"


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_matches_brute_force_on_five_requests(objective):
    rng = random.Random(f"five-{objective}")
    for _ in range(3):  # capacity <= 2 keeps the enumeration short
        _compare(rng, 5, objective, rng.choice([PLAIN, LIMITED]), max_capacity=2)


# -- hand-checked cases --------------------------------------------------------------------------------

ONE = GridRequest(origin=(2, 0), destination=(2, 3))


def test_one_request_is_picked_up_on_arrival():
    sol = solve_exact([ONE], (0, 0))
    assert (sol.pickup_times, sol.dropoff_times) == ((2,), (5,))
    assert sol.sequence == [(0, "pickup"), (0, "dropoff")]
    assert (sol.value, sol.distance, sol.end_time) == (5, 5, 5)


def test_one_request_waits_for_its_release():
    request = GridRequest((2, 0), (2, 3), release_time=10)
    sol = solve_exact([request], (0, 0))
    assert (sol.pickup_times, sol.dropoff_times, sol.value) == ((10,), (13,), 3)


def test_start_time_delays_everything():
    sol = solve_exact([ONE], (0, 0), start_time=4)
    assert (sol.pickup_times, sol.dropoff_times) == ((6,), (9,))


def test_return_to_start_counts_in_makespan_and_distance():
    sol = solve_exact([ONE], (0, 0), objective="makespan", return_to_start=True)
    assert (sol.value, sol.end_time, sol.distance) == (10, 10, 10)
    assert sol.dropoff_times == (5,)


def test_no_requests():
    sol = solve_exact([], (3, 3), start_time=2, objective="makespan")
    assert (sol.value, sol.sequence, sol.distance, sol.end_time) == (2, [], 0, 2)
    assert sol.mean_service() == 0.0


def test_passengers_at_one_cell_board_together():
    twins = [GridRequest((1, 0), (4, 0)), GridRequest((1, 0), (4, 0))]
    sol = solve_exact(twins, (0, 0), capacity=2)
    assert sol.pickup_times == (1, 1) and sol.dropoff_times == (4, 4)


def test_capacity_one_serves_one_at_a_time():
    twins = [GridRequest((1, 0), (4, 0)), GridRequest((1, 0), (4, 0))]
    sol = solve_exact(twins, (0, 0), capacity=1)
    assert sorted(sol.dropoff_times) == [4, 10]  # back to (1, 0) at 7, then 3 more steps
    onboard = 0
    for _, kind in sol.sequence:
        onboard += 1 if kind == "pickup" else -1
        assert onboard <= 1


def test_max_ride_can_require_waiting_before_the_pickup():
    # Sharing the ride to (0, 4) saves distance, but A may ride 4 steps only, and B appears at t = 10:
    # A has to be picked up at 9, not on arrival at 0.
    a = GridRequest((0, 0), (0, 4), release_time=0, max_ride=4)
    b = GridRequest((0, 1), (0, 4), release_time=10)
    sol = solve_exact([a, b], (0, 0), objective="distance")
    assert sol.value == 4
    assert sol.pickup_times == (9, 10) and sol.dropoff_times == (13, 13)


def test_release_times_are_honoured():
    rng = random.Random("release")
    for _ in range(20):
        requests = random_instance(rng, 4, **PLAIN)
        sol = solve_exact(requests, (0, 0), objective="makespan")
        assert all(p >= r.release_time for p, r in zip(sol.pickup_times, requests))


def _nearest_neighbour_service_time(requests, start, capacity):
    """Service-time sum of always driving to the closest next pickup or drop-off."""
    waiting, onboard, here, time, total = set(range(len(requests))), set(), start, 0, 0
    while waiting or onboard:
        options = [(manhattan(here, requests[j].destination), 1, j) for j in onboard]
        if len(onboard) < capacity:
            options += [(manhattan(here, requests[j].origin), 0, j) for j in waiting]
        leg, is_drop, j = min(options)
        time += leg
        if is_drop:
            here = requests[j].destination
            onboard.remove(j)
            total += time - requests[j].release_time
        else:
            here = requests[j].origin
            time = max(time, requests[j].release_time)
            waiting.remove(j)
            onboard.add(j)
    return total


def test_service_time_optimum_beats_nearest_neighbour():
    rng = random.Random("nearest")
    for _ in range(30):
        requests = random_instance(rng, rng.randint(2, 7), **PLAIN)
        capacity = rng.randint(1, 4)
        sol = solve_exact(requests, (2, 2), capacity=capacity)
        assert sol.value <= _nearest_neighbour_service_time(requests, (2, 2), capacity)


def test_paper_sized_instance_is_valid():
    rng = random.Random("paper")
    requests = [
        GridRequest(*[(rng.randrange(10), rng.randrange(10)) for _ in range(2)], release_time=t + 1)
        for t in (0, 0, 0, 10, 20, 30)
    ]
    requests = [r for r in requests if r.origin != r.destination]
    for objective in OBJECTIVES:
        assert_valid(solve_exact(requests, (5, 5), objective=objective), requests, (5, 5), 6)


# -- W / IV helpers ----------------------------------------------------------------------------------


def test_wait_and_in_vehicle_helpers():
    requests = [GridRequest((2, 0), (2, 3), release_time=1), GridRequest((0, 1), (0, 2), release_time=1)]
    sol = solve_exact(requests, (0, 0))
    waits = [p - 1 for p in sol.pickup_times]
    rides = [d - p for p, d in zip(sol.pickup_times, sol.dropoff_times)]
    assert sol.mean_wait() == sum(waits) / 2
    assert sol.mean_in_vehicle() == sum(rides) / 2
    # Measured from the request times (release - 1), each wait is one step longer.
    assert sol.mean_wait(request_times=[0, 0]) == sol.mean_wait() + 1
    assert sol.mean_service([0, 0]) == sum(d for d in sol.dropoff_times) / 2
    assert sol.mean_service() * 2 == sol.value
    with pytest.raises(ValueError, match="request times"):
        sol.mean_wait([0])


# -- bad input -----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(objective="fastest"), "unknown objective"),
        (dict(capacity=0), "capacity"),
        (dict(start_time=-1), "start_time"),
        (dict(start=(1, 2, 3)), "start"),
    ],
)
def test_bad_arguments(kwargs, message):
    arguments = dict(requests=[ONE], start=(0, 0)) | kwargs
    with pytest.raises(ValueError, match=message):
        solve_exact(**arguments)


def test_negative_request_times_are_rejected():
    with pytest.raises(ValueError, match="request 0: release_time"):
        solve_exact([GridRequest((0, 0), (1, 1), release_time=-2)], (0, 0))
    with pytest.raises(ValueError, match="request 0: max_wait"):
        solve_exact([GridRequest((0, 0), (1, 1), max_wait=-1)], (0, 0))


def test_too_many_requests():
    with pytest.raises(ValueError, match=f"at most {MAX_REQUESTS}"):
        solve_exact([ONE] * (MAX_REQUESTS + 1), (0, 0))


def test_non_request_is_rejected():
    with pytest.raises(TypeError, match="GridRequest"):
        solve_exact([((0, 0), (1, 1))], (0, 0))


def test_infeasible_max_ride_names_the_request():
    with pytest.raises(InfeasibleError, match="request 1: max_ride 2 is shorter than its trip distance 3"):
        solve_exact([ONE, GridRequest((2, 0), (2, 3), max_ride=2)], (0, 0))


def test_unreachable_max_wait_names_the_request():
    with pytest.raises(InfeasibleError, match="request 0: the vehicle reaches its origin at 9"):
        solve_exact([GridRequest((9, 0), (9, 1), release_time=0, max_wait=5)], (0, 0))


def test_jointly_infeasible_max_waits():
    # Each corner can be reached in time alone, not both.
    corners = [GridRequest((5, 0), (5, 1), max_wait=5), GridRequest((0, 5), (0, 6), max_wait=5)]
    with pytest.raises(InfeasibleError, match="together"):
        solve_exact(corners, (0, 0))
    assert isinstance(InfeasibleError("x"), ValueError)
