"""The exact single-vehicle solver on instances small enough to work out by hand (docs/mutation.md): whole
schedules per objective, each limit at its boundary, every refusal's whole message, and the rules of the
labelling (the lower bound of a state, the pickup times tried, dominance between labels) on hand-built labels.
A few dozen tiny random instances are checked against test_darp_exact's brute-force enumerator, ties included."""

from __future__ import annotations

import random
import re

import pytest
from test_darp_exact import LIMITED, PLAIN, RIDE_TIGHT, _least_schedule, _sequences, _value, random_instance

from masp.algos.darp import exact
from masp.algos.darp.exact import ExactSolution, InfeasibleError, _dominates, _insert, _Label, _Search, solve_exact
from masp.algos.darp.requests import GridRequest
from masp.networks.travel import MANHATTAN

INF = float("inf")
ONE = GridRequest(origin=(2, 0), destination=(2, 3))


def search(requests, start=(0, 0), capacity=6, objective="service_time", return_to_start=False, start_time=0):
    return _Search(list(requests), start, capacity, objective, return_to_start, start_time, MANHATTAN)


def label(time, cost=0, deadlines=(), distance=0, parent=None, event=None):
    return _Label(time, cost, deadlines, distance, parent, event)


def refuses(error, message, requests, start=(0, 0), **kwargs):
    with pytest.raises(error, match="^" + re.escape(message) + "$"):
        solve_exact(requests, start, **kwargs)


# -- the solution's helpers ----------------------------------------------------------------------------


def test_waits_rides_and_means_of_a_solution():
    sol = ExactSolution("wait", 3, (4, 9), (7, 15), [], 0, 15, (2, 8))
    assert sol.waits() == [2, 1]
    assert sol.waits([1, 5]) == [3, 4]
    assert sol.in_vehicle_times() == [3, 6]
    assert sol.mean_wait() == 1.5
    assert sol.mean_wait((0, 0)) == 6.5
    assert sol.mean_in_vehicle() == 4.5
    assert sol.mean_service() == 6.0
    assert sol.mean_service([0, 0]) == 11.0
    with pytest.raises(ValueError, match=r"^expected 2 request times, got 3$"):
        sol.waits([0, 0, 0])
    empty = ExactSolution("wait", 0, (), (), [], 0, 0, ())
    assert (empty.mean_wait(), empty.mean_in_vehicle(), empty.mean_service()) == (0.0, 0.0, 0.0)


# -- bad input and infeasibility: whole messages, limits at their boundary ----------------------------------


def test_bad_arguments_are_refused_with_whole_messages():
    refuses(ValueError, "unknown objective 'fastest'; expected one of "
            "('service_time', 'makespan', 'distance', 'wait')", [ONE], objective="fastest")  # fmt: skip
    refuses(ValueError, "capacity must be an integer >= 1, got 0", [ONE], capacity=0)
    refuses(ValueError, "capacity must be an integer >= 1, got 2.0", [ONE], capacity=2.0)
    refuses(ValueError, "start_time must be >= 0, got -1", [ONE], start_time=-1)
    refuses(ValueError, "start must be an (x, y) cell, got (1, 2, 3)", [ONE], start=(1, 2, 3))
    refuses(ValueError, "start must be an (x, y) cell, got (1,)", [ONE], start=(1,))
    refuses(
        ValueError,
        "solve_exact handles at most 10 requests (the state space grows like 3^n), got 11",
        [ONE] * 11,
    )
    refuses(TypeError, "request 1 is not a GridRequest: ((0, 0), (1, 1))", [ONE, ((0, 0), (1, 1))])
    for name in ("release_time", "max_wait", "max_ride"):
        bad = GridRequest((0, 0), (1, 1), **{name: -1})
        refuses(ValueError, f"request 1: {name} must be >= 0, got -1", [ONE, bad])


def test_limits_at_their_boundary_are_accepted():
    # ten requests, capacity 1, start time 0 and zero limits pass the checks of the arguments: the trip
    # limit of the first request then fails on its own, naming it
    tight = GridRequest((0, 0), (0, 2), max_ride=1)
    refuses(InfeasibleError, "request 0: max_ride 1 is shorter than its trip distance 2", [tight] * 10, capacity=1)
    at_once = GridRequest((0, 0), (0, 1), release_time=0, max_wait=0, max_ride=1)
    sol = solve_exact([at_once], (0, 0), capacity=1, start_time=0)
    assert (sol.pickup_times, sol.dropoff_times, sol.value) == ((0,), (1,), 1)


def test_each_request_is_checked_on_its_own_naming_it():
    refuses(
        InfeasibleError,
        "request 1: max_ride 2 is shorter than its trip distance 3",
        [ONE, GridRequest((2, 0), (2, 3), max_ride=2)],
    )
    # reached at 9 (start 2 + 7 steps), the release (3) + max_wait (5) is 8
    far = GridRequest((7, 0), (7, 1), release_time=3, max_wait=5)
    refuses(
        InfeasibleError,
        "request 1: the vehicle reaches its origin at 9 at the earliest, after release + max_wait = 8",
        [ONE, far],
        start_time=2,
    )
    # a release later than the drive: the earliest pickup is the release
    late = GridRequest((1, 0), (1, 1), release_time=6, max_wait=0)
    assert solve_exact([late], (0, 0)).pickup_times == (6,)
    # one step less wait, or one step more start time: just too late
    refuses(
        InfeasibleError,
        "request 0: the vehicle reaches its origin at 9 at the earliest, after release + max_wait = 8",
        [GridRequest((7, 0), (7, 1), release_time=3, max_wait=5)],
        start_time=2,
    )
    assert solve_exact([GridRequest((7, 0), (7, 1), release_time=3, max_wait=6)], (0, 0), start_time=2).value == 7


def test_jointly_infeasible_limits():
    corners = [GridRequest((5, 0), (5, 1), max_wait=5), GridRequest((0, 5), (0, 6), max_wait=5)]
    refuses(InfeasibleError, "no single-vehicle schedule meets all max_wait / max_ride constraints together", corners)
    assert search(corners)._beam_value(search(corners)._root()) == INF
    assert issubclass(InfeasibleError, ValueError)


# -- whole schedules worked out by hand -----------------------------------------------------------------

# Two requests on the x axis from the start (0, 0): A from (1, 0) to (5, 0), B from (2, 0) to (3, 0),
# B released at 4. Sharing the ride (A at 1, wait for B until 4, B off at 5, A off at 7) is best for the
# service time and the distance; A alone first (off at 5, back to B at 8, off at 9) drops A 2 steps earlier.
A = GridRequest((1, 0), (5, 0))
B = GridRequest((2, 0), (3, 0), release_time=4)


def schedule(sol):
    return sol.value, sol.pickup_times, sol.dropoff_times, sol.sequence, sol.distance, sol.end_time


def test_service_time_shares_the_ride():
    sol = solve_exact([A, B], (0, 0))
    assert schedule(sol) == (8, (1, 4), (7, 5), [(0, "pickup"), (1, "pickup"), (1, "dropoff"), (0, "dropoff")], 5, 7)
    assert sol.objective == "service_time" and sol.release_times == (0, 4)
    # capacity 1: A first (off at 5), then B (at (2, 0) at 8, off at 9): 5 + 5
    sol = solve_exact([A, B], (0, 0), capacity=1)
    assert schedule(sol) == (10, (1, 8), (5, 9), [(0, "pickup"), (0, "dropoff"), (1, "pickup"), (1, "dropoff")], 9, 9)


def test_each_objective_on_the_same_demand():
    shared = [(0, "pickup"), (1, "pickup"), (1, "dropoff"), (0, "dropoff")]
    # wait: A at 1 (waits 1), B at 4 (waits 0)
    sol = solve_exact([A, B], (0, 0), objective="wait")
    assert schedule(sol) == (1, (1, 4), (7, 5), shared, 5, 7)
    # distance: any order driving 0 -> 5 in one sweep; ties go to the earliest end (7)
    sol = solve_exact([A, B], (0, 0), objective="distance")
    assert schedule(sol) == (5, (1, 4), (7, 5), shared, 5, 7)
    # makespan: the end is 7 whatever the order of the two drop-offs
    sol = solve_exact([A, B], (0, 0), objective="makespan")
    assert (sol.value, sol.end_time, sol.pickup_times) == (7, 7, (1, 4))
    assert sol.objective == "makespan"


def test_return_to_start_adds_the_way_home():
    # home from (5, 0): 5 more steps, in the distance and the end, not in the drop-off times
    sol = solve_exact([A, B], (0, 0), return_to_start=True)
    assert (sol.value, sol.distance, sol.end_time, sol.dropoff_times) == (8, 10, 12, (7, 5))
    # for the distance and the wait, A first is as good (home from (3, 0) at 9): ends and lengths tie
    for objective, value in (("distance", 10), ("wait", 1)):
        sol = solve_exact([A, B], (0, 0), objective=objective, return_to_start=True)
        assert (sol.value, sol.distance, sol.end_time) == (value, 10, 12), objective
    # the end is 12 either way: shared (home from (5, 0) at 7), or A first (back from (3, 0) at 9)
    sol = solve_exact([A, B], (0, 0), objective="makespan", return_to_start=True)
    assert (sol.value, sol.end_time) == (12, 12)
    assert solve_exact([A, B], (0, 0), objective="makespan").value == 7


def test_start_time_and_start_cell():
    sol = solve_exact([A, B], (3, 0), start_time=2)
    # from (3, 0) at 2: B is not out before 4, A at (1, 0) at 4, B at (2, 0) at 5, off at 6, A off at 8
    assert schedule(sol) == (10, (4, 5), (8, 6), [(0, "pickup"), (1, "pickup"), (1, "dropoff"), (0, "dropoff")], 6, 8)
    sol = solve_exact([], (3, 3), start_time=2, objective="makespan")
    assert (sol.value, sol.sequence, sol.distance, sol.end_time) == (2, [], 0, 2)


def test_the_default_capacity_is_six():
    seven = [GridRequest((1, 0), (2, 0))] * 7
    sol = solve_exact(seven, (0, 0), objective="makespan")
    # six ride together (1 -> 2), the seventh is fetched after: back at 3, off at 4
    assert (sol.value, sorted(sol.dropoff_times)) == (4, [2] * 6 + [4])
    assert solve_exact(seven, (0, 0), objective="makespan", capacity=7).value == 2


def test_a_ride_limit_can_make_the_pickup_wait():
    # sharing the ride to (0, 4) saves distance, but A may ride 4 steps and B is out at 10: A boards at 9
    a = GridRequest((0, 0), (0, 4), release_time=0, max_ride=4)
    b = GridRequest((0, 1), (0, 4), release_time=10)
    sol = solve_exact([a, b], (0, 0), objective="distance")
    assert schedule(sol) == (
        4,
        (9, 10),
        (13, 13),
        [(0, "pickup"), (1, "pickup"), (0, "dropoff"), (1, "dropoff")],
        4,
        13,
    )
    # a max_wait of 8 forbids boarding at 9: A rides alone first, then back to B
    a = GridRequest((0, 0), (0, 4), release_time=0, max_wait=8, max_ride=4)
    sol = solve_exact([a, b], (0, 0), objective="distance")
    assert (sol.value, sol.pickup_times[0]) == (10, 0)


def test_ride_limits_at_their_boundary():
    # A may ride exactly the 4 steps it needs next to B's 1: pickup B on the way, at once
    a = GridRequest((0, 0), (0, 4), max_ride=4)
    b = GridRequest((0, 1), (0, 2), release_time=1, max_ride=1)
    sol = solve_exact([a, b], (0, 0), objective="service_time")
    assert schedule(sol) == (5, (0, 1), (4, 2), [(0, "pickup"), (1, "pickup"), (1, "dropoff"), (0, "dropoff")], 4, 4)
    # B released at 2: A would ride 5 if boarded at 0, so it waits one step
    b = GridRequest((0, 1), (0, 2), release_time=2, max_ride=1)
    sol = solve_exact([a, b], (0, 0), objective="service_time")
    assert schedule(sol) == (6, (1, 2), (5, 3), [(0, "pickup"), (1, "pickup"), (1, "dropoff"), (0, "dropoff")], 4, 5)


# -- against the brute-force enumerator, ties included -------------------------------------------------------


def best_keys(requests, start, capacity, objective, return_to_start, start_time):
    """The least (value, end time) over every visit sequence; None when none is feasible."""
    best = None
    for sequence in _sequences(len(requests), capacity):
        found = _least_schedule(sequence, requests, start, start_time)
        if found is None:
            continue
        args = (requests, sequence, *found, start, start_time, return_to_start)
        key = (_value(objective, *args), _value("makespan", *args))
        best = key if best is None else min(best, key)
    return best


@pytest.mark.parametrize("objective", exact.OBJECTIVES)
@pytest.mark.parametrize(("family", "sizes"), [(PLAIN, (1, 4)), (LIMITED, (1, 4)), (RIDE_TIGHT, (2, 3))])
def test_matches_brute_force_with_the_earliest_end_on_ties(objective, family, sizes):
    rng = random.Random(f"mutants-{objective}-{sizes}-{family['ride_chance']}")
    for _ in range(20):
        requests = random_instance(rng, rng.randint(*sizes), **family)
        start = (rng.randrange(6), rng.randrange(6))
        kwargs = dict(
            capacity=rng.randint(1, 3),
            objective=objective,
            return_to_start=rng.random() < 0.4,
            start_time=rng.randrange(0, 4),
        )
        expected = best_keys(
            requests, start, kwargs["capacity"], objective, kwargs["return_to_start"], kwargs["start_time"]
        )
        if expected is None:
            with pytest.raises(InfeasibleError):
                solve_exact(requests, start, **kwargs)
            continue
        sol = solve_exact(requests, start, **kwargs)
        args = (requests, sol.sequence, sol.pickup_times, sol.dropoff_times, start, kwargs["start_time"])
        got = tuple(_value(name, *args, kwargs["return_to_start"]) for name in (objective, "makespan", "distance"))
        assert (sol.value, sol.end_time, sol.distance) == got, (requests, start, kwargs)
        if objective != "makespan":  # makespan keeps the first optimum found: no tie-break
            assert (sol.value, sol.end_time) == expected, (requests, start, kwargs)
        else:
            assert sol.value == expected[0], (requests, start, kwargs)


# -- the labelling's rules on hand-built states ---------------------------------------------------------

# Nodes: 0 the start (0, 0); origins 1 (2, 0), 2 (0, 1), 3 (1, 1); destinations 4 (2, 3), 5 (3, 1), 6 (1, 2).
THREE = [
    GridRequest((2, 0), (2, 3), release_time=5),
    GridRequest((0, 1), (3, 1)),
    GridRequest((1, 1), (1, 2)),
]
# request 1 just picked up at its origin (node 2), request 2 delivered, request 0 still waiting
STATE = (0b110, 0b100, 2)


@pytest.mark.parametrize(
    ("objective", "home", "bound"),
    [
        # request 0 alone: at its origin at max(4 + 3, 5) = 7, off at 10 (waits 2, served in 5); request 1 off at 7
        ("service_time", False, 7 + 5 + 7),
        ("wait", False, 7 + 2),
        ("makespan", False, 10),
        ("distance", False, 3 + 6),
        ("service_time", True, 7 + 5 + 7),
        ("wait", True, 7 + 2),
        # home from (2, 3): 5 more; from (3, 1): 4 more
        ("makespan", True, 15),
        ("distance", True, 3 + 11),
    ],
)
def test_lower_bound_serves_each_remaining_request_alone(objective, home, bound):
    s = search(THREE, objective=objective, return_to_start=home)
    assert s._lower_bound(STATE, label(4, cost=7, distance=3)) == bound


def test_lower_bound_of_a_finished_schedule_is_its_value():
    done = (0b111, 0b111, 6)  # at (1, 2): 3 steps from home
    assert search(THREE, objective="makespan", return_to_start=True)._lower_bound(done, label(9, 4, (), 8)) == 12
    assert search(THREE, objective="distance", return_to_start=True)._lower_bound(done, label(9, 4, (), 8)) == 11
    assert search(THREE, objective="makespan")._lower_bound(done, label(9, 4, (), 8)) == 9
    assert search(THREE, objective="wait")._lower_bound(done, label(9, 4, (), 8)) == 4
    # request 0 delivered, at its destination (2, 3) at 10: request 1 is 4 steps away and off at 17, request 2
    # is 3 steps away and off at 14
    assert search(THREE)._lower_bound((0b001, 0b001, 4), label(10)) == 17 + 14
    # nothing picked up, at the start at 0: request 0 boards at its release 5 and is off at 8, request 1
    # boards at 1 and is off at 4, request 2 boards at 2 and is off at 3
    nothing = (0, 0, 0)
    assert search(THREE, objective="service_time")._lower_bound(nothing, label(0)) == 3 + 4 + 3


def test_delay_slope_counts_the_passengers_a_postponement_costs():
    s = {o: search(THREE, objective=o) for o in exact.OBJECTIVES}
    assert s["service_time"]._delay_slope(STATE) == 2  # two not delivered yet
    assert s["wait"]._delay_slope(STATE) == 1  # one not picked up yet
    assert s["distance"]._delay_slope(STATE) == 0
    assert s["makespan"]._delay_slope(STATE) is None
    # a max_wait on a request not picked up yet forbids postponing; one already picked up does not
    limited = [THREE[0], GridRequest((0, 1), (3, 1), max_wait=3), THREE[2]]
    assert search(limited)._delay_slope(STATE) == 2
    limited = [GridRequest((2, 0), (2, 3), release_time=5, max_wait=9), *THREE[1:]]
    assert search(limited)._delay_slope(STATE) is None
    assert search(limited)._delay_slope((0b111, 0b111, 4)) == 0
    # the limited request second, and not picked up yet
    limited = [THREE[0], GridRequest((0, 1), (3, 1), max_wait=3), THREE[2]]
    assert search(limited)._delay_slope((0b100, 0b100, 6)) is None


def test_root_label():
    assert search(THREE, start_time=3)._root() == (3, 0, (), 0, None, None)
    ridden = [*THREE[:2], GridRequest((1, 1), (1, 2), max_ride=4)]
    assert search(ridden, start_time=3)._root() == (3, 0, (INF, INF, INF), 0, None, None)


def test_a_ride_limited_pickup_is_tried_at_every_time_up_to_the_last_useful_one():
    a = GridRequest((0, 0), (0, 4), max_ride=4)
    b = GridRequest((0, 2), (0, 4), release_time=6)  # 2 steps from A's origin: A is worth boarding until 4
    s = search([a, b], objective="wait")
    assert s._latest_useful_pickup(0, 0b01) == 4
    assert s._latest_useful_pickup(0, 0b11) == -1  # nothing left to wait for
    root = s._root()
    children = s._pickups(root, 0, 0, 0b01)
    assert [c.time for c in children] == [0, 1, 2, 3, 4]
    assert [c.deadlines for c in children] == [(t + 4, INF) for t in range(5)]
    assert [c.cost for c in children] == [0, 1, 2, 3, 4]  # the wait objective: pickup - release
    assert all(c.parent is root and c.event == (0, "pickup") and c.distance == 0 for c in children)
    # a max_wait caps the times tried; no pickup at all once it is past
    capped = search([GridRequest((0, 0), (0, 4), max_wait=2, max_ride=4), b], objective="wait")
    assert [c.time for c in capped._pickups(root, 0, 0, 0b01)] == [0, 1, 2]
    assert capped._pickups(label(3, deadlines=(INF, INF)), 0, 0, 0b01) == []
    assert [c.time for c in capped._pickups(label(2, deadlines=(INF, INF)), 0, 0, 0b01)] == [2]
    # b, without a ride limit, once: at its release, 2 steps from A's origin (node 1)
    (child,) = s._pickups(label(1, 5, (6, INF), 3), 1, 1, 0b11)
    assert child == (6, 5, (6, INF), 5, child.parent, (1, "pickup"))


def test_later_pickups_reach_back_from_the_latest_release_not_picked_up():
    # C is out at 20 but 9 steps from A: boarding A is useful until 11; B (out at 8, 1 step off) until 7
    a = GridRequest((0, 0), (0, 1), max_ride=1)
    b = GridRequest((1, 0), (1, 1), release_time=8)
    c = GridRequest((9, 0), (9, 1), release_time=20)
    s = search([a, b, c])
    assert s._latest_useful_pickup(0, 0b001) == 11
    assert s._latest_useful_pickup(0, 0b101) == 7
    # the ride-limited request second, the search starting elsewhere: the way is from its own origin
    second = search([b, a, c], start=(5, 5))
    assert second._latest_useful_pickup(1, 0b010) == 11
    assert second._latest_useful_pickup(1, 0b110) == 7
    # an earliest pickup past the cap: that one time only
    assert [x.time for x in s._pickups(label(13, deadlines=(INF,) * 3), 0, 0, 0b001)] == [13]


def test_pickup_and_dropoff_costs_per_objective():
    a = GridRequest((0, 0), (0, 3), release_time=1)
    ridden = GridRequest((0, 0), (0, 3), release_time=1, max_ride=5)
    start = label(1, cost=10, deadlines=(), distance=4)
    for objective, pickup_cost, drop_cost in (
        ("wait", 10 + 2, 10 + 2),  # picked up at 3 (2 steps from (0, 2)): waited 2
        ("service_time", 10, 10 + 5),  # dropped at 6: 5 after the release
        ("distance", 10 + 2, 10 + 2 + 3),
        ("makespan", 10, 10),
    ):
        s = search([a], start=(0, 2), objective=objective)
        (picked,) = s._pickups(start, 0, 0, 0b1)
        assert (picked.time, picked.cost, picked.distance) == (3, pickup_cost, 6), objective
        dropped = s._dropoff(picked, 1, 0)
        assert dropped == (6, drop_cost, (), 9, picked, (0, "dropoff")), objective
    s = search([ridden], start=(0, 2))
    (picked,) = s._pickups(label(1, 0, (INF,), 0), 0, 0, 0b1)
    assert picked.deadlines == (8,)
    assert s._dropoff(picked, 1, 0).deadlines == (INF,)  # off board: no deadline
    assert s._dropoff(picked._replace(deadlines=(6,)), 1, 0).time == 6  # just in time
    assert s._dropoff(picked._replace(deadlines=(5,)), 1, 0) is None  # one step late


def test_children_respect_the_capacity():
    twins = [GridRequest((1, 0), (4, 0)), GridRequest((1, 0), (4, 0))]
    one_on_board = (0b01, 0, 1)
    at = label(1, deadlines=())
    for capacity, expected in ((1, [((0b01, 0b01, 3), 4)]), (2, [((0b01, 0b01, 3), 4), ((0b11, 0, 2), 1)])):
        s = search(twins, capacity=capacity)
        assert [(state, child.time) for state, child in s._children(one_on_board, at)] == expected
    # the one on board delivered: the other may board at capacity 1
    s = search(twins, capacity=1)
    assert [state for state, _ in s._children((0b01, 0b01, 3), label(4))] == [(0b11, 0b01, 2)]


def test_a_request_already_served_gives_no_reason_to_delay_a_pickup():
    # K (out at 9, 1 step from J's origin) is delivered: J, ride-limited, boards on arrival at 5 only
    k = GridRequest((1, 0), (2, 0), release_time=9)
    j = GridRequest((0, 0), (0, 1), max_ride=1)
    s = search([k, j])
    children = list(s._children((0b01, 0b01, 3), label(3, 8, (INF, INF), 3)))
    assert [(state, child.time, child.deadlines) for state, child in children] == [((0b11, 0b01, 2), 5, (INF, 6))]


def test_extend_prunes_only_labels_strictly_worse_than_the_bound():
    s = search([ONE])
    layer = {(0, 0, 0): [s._root()]}
    assert s._lower_bound((0, 0, 0), s._root()) == 5
    assert list(s._extend(layer, 5)) == [(0b1, 0, 1)]
    assert s._extend(layer, 4) == {}
    assert s._beam_value(s._root()) == 5
    # a label past the bound is skipped, the next one of its front is still extended
    dear, cheap = label(3, 9), label(0, 0)
    assert s._lower_bound((0, 0, 0), dear) == 17
    assert s._extend({(0, 0, 0): [dear, cheap]}, 6) == {(0b1, 0, 1): [(2, 0, (), 2, cheap, (0, "pickup"))]}


def test_extend_drops_a_label_that_a_later_much_cheaper_one_dominates():
    # boarding ONE at 5 for a cost of 0 beats boarding it at 2 for 10: postponing the rest of the earlier
    # one's schedule by 3 steps costs its one passenger 3
    s = search([ONE])
    early, late = label(0, 10), label(3, 0)
    children = s._extend({(0, 0, 0): [early, late]}, INF)
    assert children == {(0b1, 0, 1): [(5, 0, (), 2, late, (0, "pickup"))]}
    # for the makespan, postponing is never free: both stay
    s = search([ONE], objective="makespan")
    assert [c.time for c in s._extend({(0, 0, 0): [early, late]}, INF)[(0b1, 0, 1)]] == [2, 5]


def test_the_bounding_beam_keeps_the_labels_with_the_least_lower_bound():
    # four requests, no limits: a layer holds more than the beam's 50 labels, and the 50 least bounds lead
    # to the optimum (14 steps of waiting in all), which a beam kept in any other order misses here
    requests = [
        GridRequest((1, 5), (2, 3), release_time=9),
        GridRequest((3, 2), (4, 1), release_time=11),
        GridRequest((3, 1), (5, 2), release_time=4),
        GridRequest((0, 2), (3, 1), release_time=1),
    ]
    s = search(requests, start=(4, 1), capacity=4, objective="wait")
    assert s._beam_value(s._root()) == 14
    assert solve_exact(requests, (4, 1), capacity=4, objective="wait").value == 14


def test_search_solves_through_its_layers():
    s = search([A, B])
    assert s._beam_value(s._root()) == 8
    assert schedule(s.solve()) == schedule(solve_exact([A, B], (0, 0)))


# -- dominance between labels on one state ---------------------------------------------------------------


def test_an_earlier_or_equal_label_dominates_when_no_dearer_and_its_deadlines_no_earlier():
    assert _dominates(label(5, 3, (9,)), label(5, 3, (9,)), None)
    assert _dominates(label(4, 3, (9,)), label(5, 3, (9,)), None)
    assert not _dominates(label(5, 4, (9,)), label(5, 3, (9,)), 2)
    assert not _dominates(label(4, 3, (8,)), label(5, 3, (9,)), 2)  # earlier, but a deadline earlier too
    assert _dominates(label(4, 2, (9, 7)), label(5, 3, (8, 7)), None)
    assert _dominates(label(4, 2), label(5, 3), None)


def test_a_later_label_dominates_only_when_cheaper_by_more_than_the_delay_costs():
    # 2 steps later, 3 passengers to serve: it must be cheaper by more than 6
    assert _dominates(label(7, 0, (12,)), label(5, 7, (10,)), 3)
    assert not _dominates(label(7, 1, (12,)), label(5, 7, (10,)), 3)  # exactly 6 cheaper: the end decides
    assert not _dominates(label(7, 0, (11,)), label(5, 7, (10,)), 3)  # the deadline cannot absorb the delay
    assert not _dominates(label(7, 0, (12,)), label(5, 70, (10,)), None)  # postponing is not allowed
    assert _dominates(label(6, 0), label(5, 1), 0)
    assert not _dominates(label(6, 1), label(5, 1), 0)


def test_insert_keeps_a_pareto_front():
    early, cheap = label(3, 5), label(6, 1)
    front = [early]
    _insert(front, cheap, None)
    assert front == [early, cheap]
    _insert(front, label(4, 6), None)  # dominated by early
    assert front == [early, cheap]
    best = label(3, 1)
    _insert(front, best, None)
    assert front == [best]
    _insert(front, label(3, 1), None)  # an equal label adds nothing
    assert front == [best]
    front = [label(5, 9), label(3, 3)]
    _insert(front, label(4, 2), 1)  # dominates the later first, not the second (1 cheaper, 1 step later)
    assert front == [label(3, 3), label(4, 2)]
    # a later label cheaper by more than its delay costs: it replaces the earlier one, or keeps it out
    front = [label(3, 5)]
    _insert(front, label(4, 2), 1)
    assert front == [label(4, 2)]
    _insert(front, label(3, 4), 1)
    assert front == [label(4, 2)]
