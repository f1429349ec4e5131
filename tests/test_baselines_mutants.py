"""The heuristics and insertion planners (masp/algos/planners) on small hand-built states, every cost and choice
worked out by hand (docs/mutation.md): the stops and their scores, the greedy heuristics' claims and seats, the
actions they turn into, the route costs at each limit, cheapest insertion, the dispatchers' plans and repairs,
the insertion orders, and the rolling-horizon fallback."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from masp.algos.darp import DarpSolveError
from masp.algos.planners.heuristics import (
    DROPOFF,
    PICKUP,
    GreedyPolicy,
    NearestPolicy,
    PlannerBase,
    Stop,
    WaitAwarePolicy,
    idle_cell,
    nearest_score,
    stop_action,
    wait_aware_score,
)
from masp.algos.planners.insertion import (
    InsertionDispatcher,
    ReinsertionDispatcher,
    RollingHorizonPolicy,
    RoutePolicy,
    added_cost,
    cheapest_insertion,
    insert_requests,
    insertion_plan,
    oldest_first,
    route_cost,
    shuttle_cost,
)
from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.dynamics import FORWARD_ACTION, RIGHT_ACTION, STAY_ACTION
from masp.envs.shuttle.types import ABANDONED, ONBOARD, SERVED, UNRELEASED, WAITING, EpisodeState, Passenger, Shuttle
from masp.networks.travel import MANHATTAN


def rider(index, origin, destination, request_time=0, **kwargs) -> Passenger:
    return Passenger(index, origin, destination, request_time, **kwargs)


def waiting(index, origin, destination, request_time=0) -> Passenger:
    return Passenger(index, origin, destination, request_time, status=WAITING)


def aboard(index, destination, shuttle=0, pickup_time=0) -> Passenger:
    return Passenger(index, (0, 0), destination, 0, status=ONBOARD, pickup_time=pickup_time, shuttle=shuttle)


def trip(p: Passenger) -> list[Stop]:
    return [Stop(p, PICKUP), Stop(p, DROPOFF)]


def legs(route: list[Stop]) -> list[str]:
    """``+P1`` for a pickup of P1, ``-P1`` for its drop-off."""
    return [{PICKUP: "+", DROPOFF: "-"}[stop.kind] + stop.passenger.name for stop in route]


def fleet_env(shuttles, passengers=(), t=0, queue=None, agents=None, stop_targets=None, **options):
    """A stand-in for the env: its world, its config and the agents still live (a planner reads no more)."""
    config = build_config(n_shuttles=len(shuttles), guidance="off", **options)
    world = EpisodeState(t=t, passengers=list(passengers), shuttles=list(shuttles), waiting=list(queue or []))
    possible = [f"shuttle_{i}" for i in range(len(shuttles))]
    return SimpleNamespace(
        world=world,
        config=config,
        possible_agents=possible,
        agents=possible if agents is None else agents,
        stop_targets=stop_targets,
    )


def started(policy, env):
    policy.reset(env, 0)
    return policy


# -- stops, distances, scores ----------------------------------------------------------------


def test_a_stop_is_at_the_origin_or_the_destination_and_done_once_passed():
    p = rider(0, (1, 2), (3, 4))
    pickup, dropoff = Stop(p, PICKUP), Stop(p, DROPOFF)
    assert (pickup.cell, dropoff.cell) == ((1, 2), (3, 4))
    done = {}
    for status in (WAITING, ONBOARD, SERVED, ABANDONED):
        p.status = status
        done[status] = (pickup.done(), dropoff.done())
    assert done == {
        WAITING: (False, False),
        ONBOARD: (True, False),
        SERVED: (True, True),
        ABANDONED: (True, False),
    }


def test_manhattan_adds_both_axes_whatever_their_sign():
    assert MANHATTAN.time((1, 5), (4, 1)) == 7
    assert MANHATTAN.time((4, 1), (1, 5)) == 7
    assert MANHATTAN.time((2, 2), (2, 2)) == 0


def test_the_nearest_score_is_distance_then_drop_offs_first_then_generation_order():
    p = rider(4, (3, 0), (0, 6))
    assert nearest_score(99, 3, Stop(p, PICKUP)) == (3, True, 4)
    assert nearest_score(99, 6, Stop(p, DROPOFF)) == (6, False, 4)


def test_the_wait_aware_score_takes_half_the_wait_or_a_quarter_of_the_ride_off_the_distance():
    p = rider(2, (3, 4), (1, 9), request_time=4, pickup_time=2)
    # t = 10: 7 to the origin, waited 6; 9 to the destination, riding for 8
    assert wait_aware_score(10, 7, Stop(p, PICKUP)) == (7 - 3.0, 7, True, 2)
    assert wait_aware_score(10, 9, Stop(p, DROPOFF)) == (9 - 2.0, 9, False, 2)


def test_the_heuristics_carry_their_names_and_scores():
    nearest, wait_aware = NearestPolicy(), WaitAwarePolicy()
    assert (nearest.name, nearest.score) == ("nearest", nearest_score)
    assert (wait_aware.name, wait_aware.score) == ("wait_aware", wait_aware_score)


# -- greedy targets -------------------------------------------------------------------------


def test_a_pickup_is_claimed_by_the_shuttle_it_scores_best_for_and_ghosts_are_ignored():
    # s0 at (0, 0), s1 at (6, 0): A is 4 from s0 and 2 from s1, B 5 from s0 and 11 from s1
    a, b = waiting(0, (4, 0), (4, 4)), waiting(1, (0, 5), (9, 9), request_time=1)
    ghost = rider(2, (0, 1), (0, 2), status=SERVED)  # nearest to s0, but served: a stale queue entry
    env = fleet_env([Shuttle(0, 0, 0, 0), Shuttle(1, 6, 0, 0)], [a, b, ghost], queue=[ghost, a, b], capacity=2)
    assert started(NearestPolicy(), env).targets() == [(0, 5), (4, 0)]


def test_greedy_ties_go_to_the_lower_shuttle_then_to_its_first_option():
    a, b = waiting(0, (4, 0), (4, 4)), waiting(1, (0, 5), (9, 9))
    env = fleet_env([Shuttle(0, 9, 9, 0), Shuttle(1, 0, 0, 0)], [a, b], queue=[a, b], capacity=2)
    same = GreedyPolicy(lambda t, cell, stop: (0,), "same")
    assert started(same, env).targets() == [(4, 0), (0, 5)]


def test_a_full_shuttle_only_drops_off_and_a_free_seat_picks_up():
    a = waiting(0, (1, 0), (5, 5))
    on = aboard(1, (0, 9))
    for capacity, target in ((1, (0, 9)), (2, (1, 0))):
        env = fleet_env([Shuttle(0, 0, 0, 0, onboard=[on])], [a, on], queue=[a], capacity=capacity)
        assert started(NearestPolicy(), env).targets() == [target], capacity


def test_a_riders_drop_off_wins_a_tie_with_an_older_pickup_while_seats_are_free():
    a, on = waiting(0, (3, 0), (5, 5)), aboard(5, (0, 3))  # both 3 from (0, 0)
    env = fleet_env([Shuttle(0, 0, 0, 0, onboard=[on])], [a, on], queue=[a], capacity=2)
    assert started(NearestPolicy(), env).targets() == [(0, 3)]


def test_a_shuttle_with_nothing_to_do_has_no_target():
    a = waiting(0, (1, 0), (5, 5))
    env = fleet_env([Shuttle(0, 0, 0, 0), Shuttle(1, 3, 3, 0)], [a], queue=[a], capacity=2)
    assert started(NearestPolicy(), env).targets() == [(1, 0), None]


def test_wait_aware_prefers_the_request_that_has_waited_longer():
    # t = 10 at (0, 0): A is 3 away, made now (score 3); B is 5 away, waited 10 (score 0)
    a, b = waiting(0, (3, 0), (9, 0), request_time=10), waiting(1, (0, 5), (0, 9), request_time=0)
    env = fleet_env([Shuttle(0, 0, 0, 0)], [a, b], t=10, queue=[a, b], capacity=2)
    assert started(WaitAwarePolicy(), env).targets() == [(0, 5)]
    assert started(NearestPolicy(), env).targets() == [(3, 0)]


# -- actions --------------------------------------------------------------------------------


class Fixed(PlannerBase):
    def __init__(self, cells):
        self.cells = cells

    def targets(self):
        return list(self.cells)


def test_the_idle_cell_is_the_shuttles_own_start():
    env = fleet_env([Shuttle(0, 0, 0, 0), Shuttle(1, 0, 0, 0)], start_cells=((1, 2), (7, 3)))
    assert [idle_cell(env, s) for s in env.world.shuttles] == [(1, 2), (7, 3)]


def test_turn_actions_steer_to_the_target_or_home_and_only_live_agents_act():
    # s0 at (5, 5) facing north, target (8, 5): right turns onto the way; s1 has none, is home: it stays
    shuttles = [Shuttle(0, 5, 5, 0), Shuttle(1, 2, 2, 0)]
    env = fleet_env(shuttles, start_cells=((5, 5), (2, 2)), stay_action=True)
    policy = started(Fixed([(8, 5), None]), env)
    assert policy.act({}, {}) == {"shuttle_0": RIGHT_ACTION, "shuttle_1": STAY_ACTION}
    env.agents = ["shuttle_1"]
    assert started(Fixed([(5, 9), (2, 6)]), env).act({}, {}) == {"shuttle_1": FORWARD_ACTION}


def test_stop_actions_name_the_listed_stop_nearest_the_target():
    listed = {"shuttle_0": [None, (0, 0), (3, 3), (2, 2)], "shuttle_1": [(4, 4), (5, 4), (5, 5)]}
    env = fleet_env(
        [Shuttle(0, 0, 0, 0), Shuttle(1, 4, 4, 0)],
        start_cells=((0, 0), (5, 4)),
        action_mode="stop",
        stay_action=True,
        observation="full",
        stop_targets=lambda agent: listed[agent],
    )
    # (3, 4) is not listed: (3, 3) is 1 away; s1, with nothing to do, takes its home stop (its start)
    assert started(Fixed([(3, 4), None]), env).act({}, {}) == {"shuttle_0": 2, "shuttle_1": 1}


def test_stop_action_skips_empty_slots_and_ties_to_the_first_action():
    assert stop_action([None, (1, 0), (0, 1)], (0, 0)) == 1
    assert stop_action([(4, 4), None, (2, 2)], (2, 2)) == 2


# -- route costs ----------------------------------------------------------------------------


def test_route_cost_sums_the_drop_off_times():
    a, b = rider(0, (2, 0), (4, 0), status=WAITING), rider(1, (0, 3), (0, 5), status=WAITING)
    # from (0, 0) at t = 10: pick a at 12, drop a at 14, pick b at 21, drop b at 23
    assert route_cost((0, 0), 10, trip(a) + trip(b), 0, 1) == 14 + 23
    assert route_cost((0, 0), 10, [], 0, 1) == 0
    assert route_cost((0, 0), 10, [], 0, 1, heading=0) == 0


def test_route_cost_holds_the_seats_exactly():
    a, b, c = (rider(i, (0, i + 1), (5, i), status=WAITING) for i in range(3))
    on1, on2 = aboard(3, (0, 0)), aboard(4, (0, 0))
    both = [Stop(a, PICKUP), Stop(b, PICKUP), Stop(a, DROPOFF), Stop(b, DROPOFF)]
    assert route_cost((0, 0), 0, both, 0, 2) is not None
    assert route_cost((0, 0), 0, both, 0, 1) is None
    assert route_cost((0, 0), 0, both, 1, 3) is not None
    assert route_cost((0, 0), 0, both, 1, 2) is None
    # two aboard of two seats: dropping one frees exactly one seat
    one_free = [Stop(on1, DROPOFF), Stop(a, PICKUP), Stop(on2, DROPOFF), Stop(a, DROPOFF)]
    assert route_cost((0, 0), 0, one_free, 2, 2) == 0 + 2 + 7  # drop-offs at 0, 2 and 7
    assert route_cost((0, 0), 0, [Stop(on1, DROPOFF), Stop(a, PICKUP), Stop(b, PICKUP)], 2, 2) is None
    # a drop-off, then two pickups: the loads are 0, 1, 2
    assert route_cost((0, 0), 0, [Stop(on1, DROPOFF), Stop(b, PICKUP), Stop(c, PICKUP)], 1, 2) == 0


def test_a_request_not_made_yet_boards_the_step_after_it_is_made():
    later = rider(0, (0, 3), (0, 5), request_time=20)  # UNRELEASED
    assert later.status == UNRELEASED
    # reached at 3, boards at 21, dropped at 23
    assert route_cost((0, 0), 0, trip(later), 0, 1) == 23
    made = rider(1, (0, 3), (0, 5), request_time=1)  # made at 1, reached at 3: no wait
    assert route_cost((0, 0), 0, trip(made), 0, 1) == 5
    known = rider(2, (0, 3), (0, 5), request_time=20, status=WAITING)  # released: its time is the past
    assert route_cost((0, 0), 0, trip(known), 0, 1) == 5


def test_the_first_leg_counts_the_u_turn_the_heading_needs():
    p = rider(0, (5, 3), (5, 1), status=WAITING)  # straight behind a shuttle at (5, 5) facing north
    assert route_cost((5, 5), 10, trip(p), 0, 1, heading=0) == 10 + 2 + 2 + 2
    assert route_cost((5, 5), 10, trip(p), 0, 1, heading=2) == 10 + 4
    ahead = rider(1, (5, 7), (5, 3), status=WAITING)  # ahead first, then behind: no U-turn counted
    assert route_cost((5, 5), 10, trip(ahead), 0, 1, heading=0) == 10 + 6


# -- cheapest insertion ---------------------------------------------------------------------


def test_cheapest_insertion_puts_a_trip_where_it_costs_least_pickup_first():
    a, b = waiting(0, (0, 2), (0, 8)), waiting(1, (0, 4), (0, 6))
    shuttle = Shuttle(0, 0, 0, 0)
    # b's trip lies inside a's: pick a at 2, b at 4, drop b at 6, a at 8 (14) beats every other order
    assert legs(cheapest_insertion(shuttle, 0, trip(a), trip(b), 2)) == ["+P1", "+P2", "-P2", "-P1"]
    # with one seat it can only go before or after: before costs 6 + 14 = 20, after 8 + 14 = 22
    assert legs(cheapest_insertion(shuttle, 0, trip(a), trip(b), 1)) == ["+P2", "-P2", "+P1", "-P1"]


def test_cheapest_insertion_keeps_the_first_of_equal_positions():
    a = waiting(0, (0, 2), (0, 4))
    on = aboard(1, (0, 4))
    shuttle = Shuttle(0, 0, 0, 0, onboard=[on])
    # on's drop-off at a's destination: just before or just after a's drop-off costs the same
    assert legs(cheapest_insertion(shuttle, 0, trip(a), [Stop(on, DROPOFF)], 2)) == ["+P1", "-P2", "-P1"]
    b = waiting(2, (0, 4), (0, 4))
    assert legs(cheapest_insertion(Shuttle(0, 0, 0, 0), 0, trip(a), trip(b), 2)) == ["+P1", "+P3", "-P3", "-P1"]


def test_cheapest_insertion_tries_every_position_up_to_the_end():
    a, b = waiting(0, (0, 1), (0, 2)), waiting(1, (0, 3), (0, 4))
    far = waiting(2, (0, 5), (0, 6))
    shuttle = Shuttle(0, 0, 0, 0)
    assert legs(cheapest_insertion(shuttle, 0, trip(a) + trip(b), trip(far), 1)) == legs(trip(a) + trip(b) + trip(far))
    on = aboard(3, (0, 9))
    assert legs(cheapest_insertion(shuttle, 0, trip(a) + trip(b), [Stop(on, DROPOFF)], 2)) == [
        "+P1",
        "-P1",
        "+P2",
        "-P2",
        "-P4",
    ]


def test_cheapest_insertion_finds_nothing_when_no_position_fits_the_seats():
    a, b = waiting(0, (0, 1), (0, 2)), waiting(1, (0, 3), (0, 4))
    full = Shuttle(0, 0, 0, 0, onboard=[aboard(2, (0, 9)), aboard(3, (0, 9))])
    assert cheapest_insertion(full, 0, [Stop(a, PICKUP)], trip(b), 2) is None
    assert cheapest_insertion(full, 0, [Stop(a, PICKUP)], [Stop(b, PICKUP)], 2) is None


def test_cheapest_insertion_finds_nothing_in_a_route_already_over_capacity():
    # one seat: x's trip, then y and z aboard together; no trip fits anywhere (none may repeat x's drop-off)
    x, y, z = waiting(0, (0, 1), (0, 2)), waiting(1, (0, 3), (0, 5)), waiting(2, (0, 4), (0, 6))
    p = waiting(3, (1, 1), (1, 2))
    route = [*trip(x), Stop(y, PICKUP), Stop(z, PICKUP), Stop(y, DROPOFF), Stop(z, DROPOFF)]
    assert cheapest_insertion(Shuttle(0, 0, 0, 0), 3, route, trip(p), 1) is None


def test_cheapest_insertion_skips_the_positions_over_capacity():
    # one seat, a aboard to (0, 9): b fits only after a's drop-off, though before would be cheaper
    on = aboard(0, (0, 9))
    b = waiting(1, (0, 1), (0, 2))
    shuttle = Shuttle(0, 0, 0, 0, onboard=[on])
    assert legs(cheapest_insertion(shuttle, 0, [Stop(on, DROPOFF)], trip(b), 1)) == ["-P1", "+P2", "-P2"]


# -- insertion into the fleet ---------------------------------------------------------------


def test_a_request_goes_to_the_shuttle_where_it_adds_least():
    # s0 at (0, 0) drives x from (0, 1) to (0, 9) (cost 9); s1 waits empty at (9, 9). p from (0, 2) to
    # (0, 3) adds 3 on s0's way (3 + 9 = 12) and would cost 17 alone on s1: s0 takes it, though 12 > 17
    x, p = waiting(0, (0, 1), (0, 9)), waiting(1, (0, 2), (0, 3))
    env = fleet_env([Shuttle(0, 0, 0, 0), Shuttle(1, 9, 9, 0)], [x, p])
    routes = [trip(x), []]
    insert_requests(routes, env.world, 2, [p])
    assert [legs(r) for r in routes] == [["+P1", "+P2", "-P2", "-P1"], []]


def test_a_later_request_is_priced_on_the_route_an_earlier_one_changed():
    # x goes to s0 at (0, 0) (cost 9; 12 on s1 at (3, 2)); then p from (0, 2) to (0, 3) adds 3 on s0's new route
    # and 4 on s1: s0 takes it. Priced against s0's route before x (nothing: 12 for x and p), s1 would.
    x, p = waiting(0, (0, 1), (0, 9)), waiting(1, (0, 2), (0, 3))
    env = fleet_env([Shuttle(0, 0, 0, 0), Shuttle(1, 3, 2, 0)], [x, p])
    routes = [[], []]
    insert_requests(routes, env.world, 2, [x, p])
    assert [legs(r) for r in routes] == [["+P1", "+P2", "-P2", "-P1"], []]


def test_the_added_cost_is_what_the_trial_route_adds_to_the_completion_times():
    # x rides (0, 1) -> (0, 9); p from (0, 2) to (0, 3) on the way adds 3 (12 - 9); q, made at t = 4 (a sampled
    # future: the pair is priced by timing every trial), boards at (0, 5) at t = 5 and leaves at (0, 6)
    x, p, q = waiting(0, (0, 1), (0, 9)), waiting(1, (0, 2), (0, 3)), rider(2, (0, 5), (0, 6), request_time=4)
    world = fleet_env([Shuttle(0, 0, 0, 0)], [x, p, q]).world
    shuttle, route = world.shuttles[0], trip(x)
    base = shuttle_cost(world, shuttle, route, 2)
    for request, added in ((p, 3), (q, 6)):
        cost, trial = added_cost(world, shuttle, route, base, request, 2, None)
        assert (cost, shuttle_cost(world, shuttle, trial, 2) - base) == (added, added), request.name


def test_a_tie_between_shuttles_goes_to_the_first():
    p = waiting(0, (0, 2), (0, 3))
    env = fleet_env([Shuttle(0, 0, 0, 0), Shuttle(1, 0, 0, 0)], [p])
    routes = [[], []]
    insert_requests(routes, env.world, 2, [p])
    assert [legs(r) for r in routes] == [["+P1", "-P1"], []]


def test_a_route_over_capacity_takes_no_request():
    x, y, p = waiting(0, (0, 1), (0, 3)), waiting(1, (0, 2), (0, 4)), waiting(2, (0, 5), (0, 6))
    env = fleet_env([Shuttle(0, 0, 0, 0), Shuttle(1, 9, 9, 0)], [x, y, p])
    overfull = [Stop(x, PICKUP), Stop(y, PICKUP), Stop(x, DROPOFF), Stop(y, DROPOFF)]  # two riders, one seat
    routes = [overfull, []]
    insert_requests(routes, env.world, 1, [p])
    assert routes[0] is overfull and legs(routes[1]) == ["+P3", "-P3"]
    routes = [list(overfull)]
    insert_requests(routes, fleet_env([Shuttle(0, 0, 0, 0)]).world, 1, [p])
    assert legs(routes[0]) == legs(overfull)


def test_a_full_shuttle_takes_no_request_though_its_route_is_empty():
    # s0 carries two riders in two seats, their drop-offs not planned yet: only s1 can take p
    on1, on2, p = aboard(0, (0, 5)), aboard(1, (0, 6)), waiting(2, (0, 1), (0, 2))
    env = fleet_env([Shuttle(0, 0, 0, 0, onboard=[on1, on2]), Shuttle(1, 9, 9, 0)], [on1, on2, p])
    routes = [[], []]
    insert_requests(routes, env.world, 2, [p])
    assert [legs(r) for r in routes] == [[], ["+P3", "-P3"]]


# two shuttles at t = 5, s0 at (0, 1) and s1 at (1, 4); P1 from (0, 2) to (0, 4), P2 from (0, 0) to (3, 0).
# Oldest first: P1 costs 8 on s0 (10 on s1), then P2 adds 15 on s0 and 13 on s1: 8 + 13 = 21. Newest first:
# P2 costs 9 on s0 (13 on s1), then P1 adds 14 on s0 and 10 on s1: 9 + 10 = 19.
def two_orders():
    p1, p2 = waiting(0, (0, 2), (0, 4), request_time=0), waiting(1, (0, 0), (3, 0), request_time=1)
    env = fleet_env([Shuttle(0, 0, 1, 0), Shuttle(1, 1, 4, 0)], [p1, p2], t=5, queue=[p2, p1], capacity=2)
    return env, p1, p2


def test_requests_are_inserted_in_the_order_given():
    env, p1, p2 = two_orders()
    for order, expected in (([p1, p2], [["+P1", "-P1"], ["+P2", "-P2"]]), ([p2, p1], [["+P2", "-P2"], ["+P1", "-P1"]])):
        routes = [[], []]
        insert_requests(routes, env.world, 2, order)
        assert [legs(r) for r in routes] == expected


def test_oldest_first_sorts_by_request_time_keeping_ties_in_order():
    a, b, c = waiting(0, (0, 0), (1, 1), 5), waiting(1, (0, 0), (1, 1), 2), waiting(2, (0, 0), (1, 1), 5)
    assert oldest_first([a, b, c]) == [b, a, c]


def test_the_dispatcher_inserts_new_requests_oldest_first_and_keeps_its_routes():
    env = two_orders()[0]
    dispatcher = started(InsertionDispatcher(), env)
    assert dispatcher.name == "dispatch"
    assert dispatcher.targets() == [(0, 2), (0, 0)]
    assert [legs(r) for r in dispatcher.routes] == [["+P1", "-P1"], ["+P2", "-P2"]]


def test_insertion_plan_tries_newest_first_when_asked():
    env, p1, p2 = two_orders()
    world = env.world
    assert [legs(r) for r in insertion_plan(world, 2, [p1, p2])] == [["+P1", "-P1"], ["+P2", "-P2"]]
    assert [legs(r) for r in insertion_plan(world, 2, [p1, p2], orders=2)] == [["+P2", "-P2"], ["+P1", "-P1"]]


def test_of_equally_cheap_plans_the_oldest_first_one_is_kept():
    # t = 3, s0 at (1, 3), s1 at (2, 2); P1 from (2, 3) to (0, 3), P2 from (0, 1) to (1, 0). Oldest first:
    # P1 costs 6 on either (s0 takes the tie), then P2 adds 10 on s0 and 8 on s1. Newest first: P2 costs 8 on
    # either (s0), then P1 adds 8 on s0 and 6 on s1. Both plans cost 14
    p1, p2 = waiting(0, (2, 3), (0, 3)), waiting(1, (0, 1), (1, 0), request_time=1)
    world = fleet_env([Shuttle(0, 1, 3, 0), Shuttle(1, 2, 2, 0)], [p1, p2], t=3, capacity=2).world
    newest = [[], []]
    insert_requests(newest, world, 2, [p2, p1])
    assert fleet_cost(world, newest) == 14 and [legs(r) for r in newest] == [["+P2", "-P2"], ["+P1", "-P1"]]
    plan = insertion_plan(world, 2, [p1, p2], orders=2)
    assert fleet_cost(world, plan) == 14 and [legs(r) for r in plan] == [["+P1", "-P1"], ["+P2", "-P2"]]


def test_the_reinsertion_dispatcher_replans_every_waiting_request_at_every_step():
    env = two_orders()[0]
    single, double = started(ReinsertionDispatcher(), env), started(ReinsertionDispatcher(orders=2), env)
    assert (single.name, double.name) == ("reinsert", "reinsert_2")
    assert double.targets() == [(0, 0), (0, 2)]
    assert single.targets() == [(0, 2), (0, 0)]
    assert single.targets() == [(0, 2), (0, 0)]  # nothing new: planned again all the same
    # s0 moves to (3, 1): P1 now costs 11 on s0 and 10 on s1, then P2 adds 12 on s0 and 17 on s1, so both
    # requests move, P1 planned on s0 a step ago included
    env.world.shuttles[0].x = 3
    assert single.targets() == [(0, 0), (0, 2)]
    assert [legs(r) for r in single.routes] == [["+P2", "-P2"], ["+P1", "-P1"]]


def test_reinsertion_orders_must_be_a_positive_integer():
    with pytest.raises(ValueError, match=r"^orders must be an integer >= 1, got 0$"):
        ReinsertionDispatcher(orders=0)
    assert ReinsertionDispatcher(orders=1).orders == 1


# three requests at t = 5, s0 at (3, 0) and s1 at (4, 4): of the six orders only P2, P3, P1 reaches the
# cheapest plan (37); oldest and newest first cost 39 and 40. The clock seeds the shuffled orders: at t = 5
# the first is P2, P3, P1.
def three_orders(t=5):
    ps = [waiting(0, (1, 3), (2, 3)), waiting(1, (1, 0), (3, 4)), waiting(2, (4, 0), (3, 3))]
    env = fleet_env([Shuttle(0, 3, 0, 0), Shuttle(1, 4, 4, 0)], ps, t=t, queue=ps, capacity=2)
    return env.world, ps


def fleet_cost(world, routes, capacity=2):
    return sum(route_cost(s.cell, world.t, r, len(s.onboard), capacity) for s, r in zip(world.shuttles, routes))


def test_shuffled_orders_are_drawn_from_the_clock_and_the_cheapest_plan_is_kept():
    world, ps = three_orders()
    assert fleet_cost(world, insertion_plan(world, 2, ps, orders=2)) == 39
    plans = [insertion_plan(world, 2, ps, orders=3) for _ in range(20)]
    assert {fleet_cost(world, plan) for plan in plans} == {37}
    assert len({str([legs(r) for r in plan]) for plan in plans}) == 1


def test_insertion_plan_drops_the_riders_off_first():
    on1, on2 = aboard(0, (0, 6)), aboard(1, (0, 2))
    p = waiting(2, (0, 3), (0, 4))
    env = fleet_env([Shuttle(0, 0, 0, 0, onboard=[on1, on2])], [on1, on2, p], capacity=3)
    assert [legs(r) for r in insertion_plan(env.world, 3, [p])] == [["-P2", "+P3", "-P3", "-P1"]]
    assert [legs(r) for r in insertion_plan(env.world, 3, [])] == [["-P2", "-P1"]]


# -- route bookkeeping ----------------------------------------------------------------------


class Recording(RoutePolicy):
    def __init__(self, every_step=False):
        self.every_step = every_step
        self.calls = []

    def plan(self, new):
        self.calls.append([p.name for p in new])


def test_routes_are_planned_when_a_request_appears_or_at_every_step_with_work_left():
    a = waiting(0, (0, 3), (0, 5))
    ghost = rider(1, (0, 1), (0, 2), status=SERVED)
    env = fleet_env([Shuttle(0, 0, 0, 0)], [a, ghost], queue=[ghost, a])
    policy = started(Recording(), env)
    assert policy.routes == [[]] and policy.known == set()
    assert policy.targets() == [None] and policy.calls == [["P1"]]
    assert policy.targets() == [None] and policy.calls == [["P1"]]  # known now
    keen = started(Recording(every_step=True), env)
    keen.targets()
    keen.targets()  # no route: nothing to re-plan
    assert keen.calls == [["P1"]]
    keen.routes = [trip(a)]
    assert keen.targets() == [(0, 3)] and keen.calls == [["P1"], []]


def test_reconcile_drops_passed_stops_and_hands_a_rider_to_the_shuttle_that_took_it():
    # t = 5: A boarded s0 as planned, B gave up, C boarded s1 instead of s0, D still waits
    a = aboard(0, (0, 4), shuttle=0)
    b = rider(1, (1, 0), (2, 0), status=ABANDONED)
    c = aboard(2, (9, 5), shuttle=1)
    d = waiting(3, (0, 2), (0, 3))
    shuttles = [Shuttle(0, 0, 0, 0, onboard=[a]), Shuttle(1, 9, 0, 0, onboard=[c])]
    env = fleet_env(shuttles, [a, b, c, d], t=5, queue=[d], capacity=2)
    policy = started(Recording(), env)
    plan = [Stop(a, PICKUP), *trip(b), Stop(c, PICKUP), Stop(a, DROPOFF), Stop(c, DROPOFF), *trip(d)]
    policy.routes = [plan, []]
    policy.known = {id(d)}
    assert policy.targets() == [(0, 4), (9, 5)]
    assert [legs(r) for r in policy.routes] == [["-P1", "+P4", "-P4"], ["-P3"]]
    assert policy.calls == []


def test_an_unplanned_rider_is_dropped_off_where_it_costs_least():
    # s0 at (0, 0) planned D from (0, 4) to (0, 8); E boarded on the way, for (0, 2): drop it first
    d, e = waiting(0, (0, 4), (0, 8)), aboard(1, (0, 2))
    env = fleet_env([Shuttle(0, 0, 0, 0, onboard=[e])], [d, e], queue=[d], capacity=2)
    policy = started(Recording(), env)
    policy.routes, policy.known = [trip(d)], {id(d)}
    assert policy.targets() == [(0, 2)]
    assert legs(policy.routes[0]) == ["-P2", "+P1", "-P1"]


def test_a_route_the_seats_no_longer_fit_is_rebuilt_riders_first():
    # two seats; s0 at (0, 0) planned D and F together, then E and G boarded it unplanned: no drop-off of
    # one rider alone fits the route, so it is rebuilt: E's and G's drop-offs (3 + 4), D's trip after them
    # (pick at 7, drop at 11), then F's: picked before D or after, both drop-offs at 11 and 12, the first kept
    d, f = waiting(0, (0, 1), (0, 5)), waiting(1, (0, 2), (0, 6))
    e, g = aboard(2, (0, 3)), aboard(3, (0, 4))
    env = fleet_env([Shuttle(0, 0, 0, 0, onboard=[e, g])], [d, f, e, g], queue=[d, f], capacity=2)
    policy = started(Recording(), env)
    plan = [Stop(d, PICKUP), Stop(f, PICKUP), Stop(d, DROPOFF), Stop(f, DROPOFF)]
    policy.routes, policy.known = [plan], {id(d), id(f)}
    policy.targets()
    assert legs(policy.routes[0]) == ["-P3", "-P4", "+P2", "+P1", "-P1", "-P2"]
    assert policy.known == {id(d), id(f)} and policy.calls == []


# -- rolling horizon ------------------------------------------------------------------------


def test_rolling_horizon_takes_the_solvers_routes():
    env, p1, p2 = two_orders()
    solved = [[Stop(p2, PICKUP), Stop(p2, DROPOFF)], trip(p1)]
    policy = started(RollingHorizonPolicy(lambda world, capacity: solved, "fixed"), env)
    assert (policy.name, policy.every_step, policy.fallbacks) == ("fixed", False, 0)
    assert policy.targets() == [(0, 0), (0, 2)] and policy.routes is solved
    assert RollingHorizonPolicy(lambda world, capacity: solved, "keen", every_step=True).every_step is True


def test_rolling_horizon_falls_back_to_inserting_the_new_requests_oldest_first():
    env = two_orders()[0]
    seen = []

    def fails(world, capacity):
        seen.append((world, capacity))
        raise DarpSolveError("no plan in time")

    policy = started(RollingHorizonPolicy(fails, "fails"), env)
    assert policy.targets() == [(0, 2), (0, 0)]
    assert [legs(r) for r in policy.routes] == [["+P1", "-P1"], ["+P2", "-P2"]]
    assert policy.fallbacks == 1 and seen == [(env.world, 2)]
    env.world.waiting.append(waiting(2, (5, 5), (6, 6), request_time=5))
    policy.targets()
    assert policy.fallbacks == 2
