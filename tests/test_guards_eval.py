"""Guards on the two judges of every result, on hand-built inputs with hand-computed answers: the evaluator's
statistics (the 95% interval, the paired differences and which episodes may be paired) and the DARP checker
(capacity, ride times, route duration, and the schedule it builds to meet them)."""

import math

import numpy as np
import pandas as pd
import pytest

from masp.algos.darp.check import check_routes, route_schedule
from masp.algos.darp.instance import DarpInstance
from masp.eval.stats import compare, describe, paired_differences, summarize

# -- the statistics ---------------------------------------------------------------------------------------------

T_975_3 = 3.182446305284263  # Student's t, 97.5% quantile, 3 degrees of freedom


def test_describe_gives_a_95_percent_t_interval_with_the_sample_deviation():
    result = describe(np.array([1.0, 2.0, 3.0, 4.0, np.nan]))  # the NaN is left out
    std = math.sqrt(5 / 3)  # sample variance of 1..4: (2.25 + 0.25 + 0.25 + 2.25) / 3
    half = T_975_3 * std / 2
    assert result["n"] == 4 and result["mean"] == 2.5 and result["median"] == 2.5
    assert result["std"] == pytest.approx(std)
    assert result["ci95"] == pytest.approx([2.5 - half, 2.5 + half])
    assert describe(np.array([7.0]))["ci95"] == [7.0, 7.0]


def rows(method: str, values: list[float], released: list[int]) -> list[dict]:
    return [
        {
            "method": method,
            "episode": episode,
            "mean_service": value,
            "requests": 6,
            "released": count,
            "served": count,
            "unserved": 6 - count,
            "ended_early": count < 6,
            "status": "ok",
        }
        for episode, (value, count) in enumerate(zip(values, released))
    ]


# Episodes 0-3 are paired: a ties, loses by 2, wins by 1, wins by 2. In episode 4 a saw fewer requests than b,
# in episode 5 more: neither may be paired (their means are over other passengers).
PAIRED = pd.DataFrame(
    rows("a", [10.0, 12.0, 9.0, 8.0, 1.0, 30.0], [6, 6, 6, 6, 5, 6])
    + rows("b", [10.0, 10.0, 10.0, 10.0, 10.0, 10.0], [6, 6, 6, 6, 6, 5])
)


def test_paired_differences_pair_only_episodes_with_the_same_passengers():
    pairs = paired_differences(PAIRED, "a", "b", "mean_service")
    assert list(pairs.index) == [0, 1, 2, 3]
    assert pairs["pct_diff"].tolist() == pytest.approx([0.0, 0.2, -0.1, -0.2])  # (a - b) / b


def test_compare_counts_wins_ties_and_losses_lower_is_better():
    result = compare(PAIRED, "b", metrics=("mean_service",))["a"]["mean_service"]
    assert result["episodes"] == 4
    assert (result["win_rate"], result["tie_rate"], result["loss_rate"]) == (0.5, 0.25, 0.25)
    assert result["mean_diff"] == pytest.approx(-0.25)
    assert result["pct_diff"]["mean"] == pytest.approx(-0.025)
    half = T_975_3 * np.std([0.0, 2.0, -1.0, -2.0], ddof=1) / 2
    assert result["diff_ci95"] == pytest.approx([-0.25 - half, -0.25 + half])


def test_summarize_leaves_early_ended_episodes_out_of_the_means_and_counts_them():
    entry = summarize(PAIRED)["a"]
    assert entry["episodes"] == 6 and entry["episodes_ended_early"] == 1
    assert entry["mean_service"]["n"] == 5 and entry["mean_service"]["mean"] == pytest.approx(69 / 5)
    assert (entry["requests"], entry["served"], entry["unserved"]) == (36, 35, 1)


# -- the DARP checker -------------------------------------------------------------------------------------------

BIG = 1000.0


def line_instance(xs: list[float], windows: list[tuple[float, float]], capacity=6, ride=BIG, duration=BIG):
    """A Cordeau-layout instance on the x axis: ``xs`` and ``windows`` for the pickups then the drop-offs; both
    depots at x = 0 with the window [0, BIG], no service times, one seat per request."""
    n = len(xs) // 2
    coords = np.array([[x, 0.0] for x in [0.0, *xs, 0.0]])
    starts, ends = zip((0.0, BIG), *windows, (0.0, BIG))
    return DarpInstance(
        name="line",
        n_vehicles=1,
        n_requests=n,
        max_route_duration=duration,
        capacity=capacity,
        max_ride_time=ride,
        coords=coords,
        service_time=np.zeros(2 * n + 2),
        load=np.array([0] + [1] * n + [-1] * n + [0]),
        tw_start=np.array(starts),
        tw_end=np.array(ends),
        start_depot=0,
        end_depot=2 * n + 1,
        distance=np.abs(coords[:, None, 0] - coords[None, :, 0]),
    )


OPEN = (0.0, BIG)


def test_the_checker_allows_exactly_the_capacity_on_board():
    # two requests 10 -> 20 and 15 -> 25: riding together needs two seats
    xs, windows = [10.0, 15.0, 20.0, 25.0], [OPEN] * 4
    both_on_board, one_at_a_time = [[1, 2, 3, 4]], [[1, 3, 2, 4]]
    assert check_routes(line_instance(xs, windows, capacity=2), both_on_board) == pytest.approx(50.0)
    with pytest.raises(ValueError, match=r"capacity exceeded on vehicle 0 at node 2: load 2 > 1"):
        check_routes(line_instance(xs, windows, capacity=1), both_on_board)
    assert check_routes(line_instance(xs, windows, capacity=1), one_at_a_time) == pytest.approx(60.0)


def test_the_checker_delays_the_departure_and_measures_the_route_from_it():
    """A pickup at x = 10 that opens at t = 50: the vehicle leaves at 40, so the route lasts 40 (50 -> 60 ->
    back at 80), not the 80 a departure at 0 would make it."""
    xs, windows = [10.0, 20.0], [(50.0, 60.0), OPEN]
    assert route_schedule(line_instance(xs, windows), [0, 1, 2, 3]).tolist() == [40.0, 50.0, 60.0, 80.0]
    assert check_routes(line_instance(xs, windows, duration=40.0), [[1, 2]]) == pytest.approx(40.0)
    with pytest.raises(ValueError, match=r"route duration exceeded on vehicle 0: 40\.000000 > 39"):
        check_routes(line_instance(xs, windows, duration=39.0), [[1, 2]])


def test_the_checker_delays_a_pickup_to_keep_a_ride_short_and_refuses_a_ride_that_cannot_be():
    """Request 1 rides 10 -> 30, request 2 boards at x = 20 no earlier than t = 50. Leaving late, request 1
    boards at 40 and rides 20; that is the least its ride can be, so a limit of 19 is infeasible."""
    xs, windows = [10.0, 20.0, 30.0, 30.0], [OPEN, (50.0, 60.0), OPEN, OPEN]
    route = [[1, 2, 3, 4]]
    begin = route_schedule(line_instance(xs, windows), [0, 1, 2, 3, 4, 5])
    assert begin.tolist() == [30.0, 40.0, 50.0, 60.0, 60.0, 90.0]
    assert check_routes(line_instance(xs, windows, ride=20.0), route) == pytest.approx(60.0)
    with pytest.raises(ValueError, match=r"ride time exceeded on vehicle 0 for request 1: 20\.000000 > 19"):
        check_routes(line_instance(xs, windows, ride=19.0), route)


def test_the_checker_refuses_a_time_window_it_cannot_meet():
    xs, windows = [10.0, 20.0], [OPEN, (0.0, 15.0)]  # the drop-off 20 away must start by 15
    with pytest.raises(ValueError, match=r"time window violated on vehicle 0 at node 2: service starts at 20"):
        check_routes(line_instance(xs, windows), [[1, 2]])
