"""Cheapest insertion (masp/algos/planners/insertion.py) against its definition, and its time windows: the
route and completion time ``cheapest_insertion`` and ``added_cost`` return are those of the best of every
position tried one by one (the fast pricing of a request's pair of stops and the general path alike), with and
without windows; the windows' defaults and bounds; a route rebuilt when a passenger boarded unplanned; the
onboard drop-offs timed by the world's own travel times. Written where mutation testing
(``benchmarks/mutation.py``) found these untested."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_baselines_mutants import fleet_env, legs, started, trip

from masp.algos.planners.heuristics import DROPOFF, PICKUP, Stop
from masp.algos.planners.insertion import (
    DEFAULT,
    KnnInsertionDispatcher,
    RoutePolicy,
    Windows,
    added_cost,
    cheapest_insertion,
    check_window_options,
    env_windows,
    insertion_plan,
    route_cost,
)
from masp.envs.shuttle.types import ONBOARD, UNRELEASED, WAITING, EpisodeState, Passenger, Shuttle
from masp.networks.travel import MANHATTAN


def _instance(seed: int):
    """A random shuttle on a 6 x 6 grid with riders aboard, a valid route of their drop-offs and other trips
    (some requests not made yet), and a new request: (shuttle, t, route, new request, capacity)."""
    rng = random.Random(seed)

    def cell():
        return (rng.randrange(6), rng.randrange(6))

    t = rng.randrange(20)
    index = iter(range(100))
    aboard = [
        Passenger(next(index), cell(), cell(), 0, status=ONBOARD, pickup_time=0, shuttle=0)
        for _ in range(rng.randrange(3))
    ]
    shuttle = Shuttle(0, *cell(), rng.randrange(4), onboard=aboard)
    route = [Stop(p, DROPOFF) for p in aboard]
    rng.shuffle(route)
    for _ in range(rng.randrange(3)):  # a trip somewhere in the route, pickup before drop-off
        status = UNRELEASED if rng.random() < 0.3 else WAITING
        p = Passenger(next(index), cell(), cell(), t + rng.randrange(-5, 8), status=status)
        i = rng.randrange(len(route) + 1)
        j = rng.randrange(i, len(route) + 1)
        route = route[:i] + [Stop(p, PICKUP)] + route[i:j] + [Stop(p, DROPOFF)] + route[j:]
    if rng.random() < 0.3:  # a request not made yet, as a look-ahead planner's sampled future holds them
        new = Passenger(next(index), cell(), cell(), t + rng.randrange(1, 8), status=UNRELEASED)
    else:
        new = Passenger(next(index), cell(), cell(), t - rng.randrange(4), status=WAITING)
    return shuttle, t, route, new, rng.randrange(1, 4)


def _by_every_position(shuttle, t, route, stops, capacity, windows):
    """The definition: every position of the stops (pickup before its drop-off) timed whole, the least total
    completion time kept, ties to the earliest positions; (route, cost) or None."""
    best = None
    n = len(route)
    one = len(stops) == 1
    for i, j in [(first, last) for first in range(n + 1) for last in ([first] if one else range(first, n + 1))]:
        trial = route[:i] + stops[:1] + route[i:j] + stops[1:] + route[j:]
        cost = route_cost(shuttle.cell, t, trial, len(shuttle.onboard), capacity, None, MANHATTAN, windows)
        if cost is not None and (best is None or cost < best[1]):
            best = (trial, cost)
    return best


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32), windowed=st.booleans())
def test_cheapest_insertion_is_the_best_of_every_position(seed, windowed):
    shuttle, t, route, new, capacity = _instance(seed)
    windows = Windows(max_wait=6, max_delay=8) if windowed else None
    pair = [Stop(new, PICKUP), Stop(new, DROPOFF)]
    for stops in (pair, pair[1:]):  # a request's two stops (the fast path where all are made), or one stop
        expected = _by_every_position(shuttle, t, route, stops, capacity, windows)
        got = cheapest_insertion(shuttle, t, route, stops, capacity, MANHATTAN, windows)
        assert (got is None) == (expected is None)
        if got is not None:
            assert legs(got) == legs(expected[0])
    base = route_cost(shuttle.cell, t, route, len(shuttle.onboard), capacity, None, MANHATTAN)
    world = EpisodeState(t=t, passengers=[], shuttles=[shuttle], waiting=[])
    fit = added_cost(world, shuttle, route, base or 0, new, capacity, windows)
    expected = _by_every_position(shuttle, t, route, pair, capacity, windows)
    assert (fit is None) == (expected is None) or base is None
    if fit is not None and expected is not None:
        assert fit[0] == expected[1] - (base or 0) and legs(fit[1]) == legs(expected[0])  # the cost it adds


def test_the_general_path_places_a_pair_among_requests_not_made_yet():
    """A route holding a request not made yet is priced by timing each trial; the pair may go apart."""
    later = Passenger(0, (0, 5), (0, 7), 5, status=UNRELEASED)  # boards at 6 at the earliest
    p = Passenger(1, (0, 1), (0, 7), 0, status=WAITING)
    shuttle = Shuttle(0, 0, 0, 0)
    # pick p at 1, the later one at 6 (reached at 5), drop both at 8: 16, the first of the two orders that tie
    route = cheapest_insertion(shuttle, 0, trip(later), trip(p), 2)
    assert legs(route) == ["+P2", "+P1", "-P2", "-P1"]
    assert route_cost((0, 0), 0, route, 0, 2) == 8 + 8
    # one seat: p's trip first (7, then the later one dropped at 11: 18) beats it after (8 + 20)
    assert legs(cheapest_insertion(shuttle, 0, trip(later), trip(p), 1)) == ["+P2", "-P2", "+P1", "-P1"]


# -- windows ---------------------------------------------------------------------------------------
def test_the_window_options_default_to_the_env_and_twice_max_wait():
    env = fleet_env([Shuttle(0, 0, 0, 0)], max_wait=5)
    assert env_windows(env, DEFAULT, DEFAULT) == Windows(5, 10)
    assert env_windows(env, 3, DEFAULT) == Windows(3, 6)
    assert env_windows(env, None, DEFAULT) is None  # no wait bound, so no default delay bound
    assert env_windows(env, None, 4) == Windows(None, 4)
    assert env_windows(env, 3, None) == Windows(3, None)
    assert env_windows(env, None, None) is None
    assert env_windows(fleet_env([Shuttle(0, 0, 0, 0)]), DEFAULT, DEFAULT) is None  # the config has no max_wait


@pytest.mark.parametrize("name", ["max_wait", "max_delay"])
def test_a_window_longer_than_any_episode_is_refused_in_one_line(name):
    options = {"max_wait": DEFAULT, "max_delay": DEFAULT, name: 10**9}
    with pytest.raises(ValueError, match=rf"^{name} must be None or an integer in \[0, 1000000\]"):
        check_window_options(**options)
    with pytest.raises(ValueError, match=rf"^{name} must be"):
        KnnInsertionDispatcher(**options)
    assert KnnInsertionDispatcher().k == 8  # the documented default: the 8 nearest vehicles


def test_a_drop_off_bound_reads_each_requests_direct_trip_once():
    calls = []

    class Counted:
        def time(self, a, b):
            calls.append((a, b))
            return MANHATTAN.time(a, b)

    windows = Windows(max_wait=None, max_delay=2)
    near, far = Passenger(0, (0, 0), (0, 3), 10), Passenger(1, (0, 0), (4, 4), 20)
    for _ in range(3):
        assert windows.limit(Stop(near, DROPOFF), Counted()) == 10 + 3 + 2
        assert windows.limit(Stop(far, DROPOFF), Counted()) == 20 + 8 + 2
    assert calls == [((0, 0), (0, 3)), ((0, 0), (4, 4))]  # one each, then cached by request


# -- routes rebuilt, onboard drop-offs --------------------------------------------------------------
def test_a_route_over_the_seats_after_an_unplanned_boarding_is_rebuilt_drop_offs_first():
    on1 = Passenger(0, (0, 0), (0, 5), 0, status=ONBOARD, pickup_time=0, shuttle=0)
    on2 = Passenger(1, (0, 0), (0, 2), 0, status=ONBOARD, pickup_time=0, shuttle=0)  # boarded unplanned
    a = Passenger(2, (0, 3), (0, 4), 0, status=WAITING)
    shuttle = Shuttle(0, 0, 0, 0, onboard=[on1, on2])
    policy = started(RoutePolicy(), fleet_env([shuttle], [on1, on2, a], capacity=2))
    planned = [*trip(a), Stop(on1, DROPOFF)]  # made with one rider aboard: a's pickup is now a third rider
    # drop on2 at 2, then a's trip (4) before on1 (5): the seats hold, 2 + 4 + 5 = 11
    assert legs(policy._rebuilt(shuttle, planned)) == ["-P2", "+P3", "-P3", "-P1"]


def test_the_onboard_drop_offs_are_ordered_by_the_worlds_travel_times():
    class Lopsided:  # a step east or west takes ten, north or south one
        def time(self, a, b):
            return 10 * abs(a[0] - b[0]) + abs(a[1] - b[1])

    east = Passenger(0, (0, 0), (1, 0), 0, status=ONBOARD, pickup_time=0, shuttle=0)
    north = Passenger(1, (0, 0), (0, 3), 0, status=ONBOARD, pickup_time=0, shuttle=0)
    shuttle = Shuttle(0, 0, 0, 0, onboard=[east, north])
    world = EpisodeState(t=0, passengers=[east, north], shuttles=[shuttle], waiting=[], travel=Lopsided())
    # by Manhattan steps east first (1 + 5); by these times north first (3 + 16 against 10 + 23)
    assert legs(insertion_plan(world, 2, [])[0]) == ["-P2", "-P1"]
    world.travel = MANHATTAN
    assert legs(insertion_plan(world, 2, [])[0]) == ["-P1", "-P2"]
