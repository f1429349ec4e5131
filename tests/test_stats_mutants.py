"""The evaluator's statistics on small hand-made tables whose every number is worked out by hand, so that a
changed operator, bound or count in masp/eval/stats.py fails a test (docs/mutation.md)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest
import scipy.stats

from masp.eval.stats import (
    compare,
    describe,
    ended_early,
    frame,
    paired_differences,
    served_counts,
    summarize,
    without_requests,
)


def row(method, episode, wait, served=2, requests=2, **extra):
    base = {
        "method": method,
        "episode": episode,
        "mean_wait": wait,
        "mean_in_vehicle": 1.0,
        "end_time": 10.0 + episode,
        "mean_service": 1.0,
        "distance": 5.0,
        "requests": requests,
        "served": served,
        "status": "ok",
        "ended_early": False,
    }
    return {**base, **extra}


def test_frame_makes_numbers_of_text_and_flags_of_ended_early():
    df = frame(
        [
            row("a", 0, "3.5", ended_early=0, released="2", distance="7"),
            row("a", 1, "broken", ended_early=1, released=2, distance=8),
        ]
    )
    assert df["distance"].tolist() == [7, 8]
    assert df["mean_wait"].tolist()[0] == 3.5 and math.isnan(df["mean_wait"].tolist()[1])
    assert df["released"].tolist() == [2, 2] and df["released"].dtype.kind in "if"
    assert df["ended_early"].tolist() == [False, True] and df["ended_early"].dtype == bool
    for column in ("mean_in_vehicle", "end_time", "mean_service", "distance", "requests", "served"):
        assert df[column].dtype.kind in "if", column
    untouched = frame([row("a", 0, 1.0, note="7")])
    assert untouched["note"].tolist() == ["7"]  # only the known numeric columns are converted


def test_row_flags_and_unserved_counts():
    rows = [row("a", 0, 1.0, served=1), row("a", 1, 1.0, requests=0, served=0)]
    df = frame([{k: v for k, v in r.items() if k != "ended_early"} for r in rows])  # rows of an older report
    assert ended_early(df).tolist() == [False, False] and ended_early(df).index.equals(df.index)
    assert without_requests(df).tolist() == [False, True]
    assert df["unserved"].tolist() == [1, 0]  # rows written before every row held it
    # an offline row that found no schedule says itself how many it left
    assert frame([row("a", 0, 1.0, unserved="5")])["unserved"].tolist() == [5]
    df["ended_early"] = [True, False]
    assert ended_early(df).tolist() == [True, False]


def test_describe_of_no_values_is_all_nan():
    out = describe(np.array([np.nan, np.nan]))
    assert out["n"] == 0
    assert all(math.isnan(out[key]) for key in ("mean", "median", "min", "max", "std"))
    assert len(out["ci95"]) == 2 and all(math.isnan(v) for v in out["ci95"])


def test_describe_of_one_value_has_no_spread():
    assert describe(np.array([4.0, np.nan])) == {
        "n": 1,
        "mean": 4.0,
        "median": 4.0,
        "min": 4.0,
        "max": 4.0,
        "std": 0.0,
        "ci95": [4.0, 4.0],
    }


def test_describe_of_two_values_has_their_spread():
    out = describe(np.array([1.0, 3.0]))
    half = scipy.stats.t.ppf(0.975, 1) * math.sqrt(2) / math.sqrt(2)
    assert out["std"] == pytest.approx(math.sqrt(2)) and out["ci95"] == pytest.approx([2.0 - half, 2.0 + half])


def test_describe_gives_the_t_interval_of_the_mean():
    values = np.array([1.0, 2.0, 6.0, np.nan])
    out = describe(values)
    std = np.std([1.0, 2.0, 6.0], ddof=1)
    half = scipy.stats.t.ppf(0.975, 2) * std / math.sqrt(3)
    assert out["n"] == 3 and out["mean"] == 3.0 and out["median"] == 2.0
    assert out["min"] == 1.0 and out["max"] == 6.0
    assert out["std"] == pytest.approx(std)
    assert out["ci95"] == pytest.approx([3.0 - half, 3.0 + half])


def test_summarize_counts_every_kind_of_episode_apart():
    rows = [
        row("a", 0, 2.0),
        row("a", 1, 4.0, served=1),
        row("a", 2, 100.0, ended_early=True, requests=3, served=1),
        row("a", 3, math.nan, requests=0, served=0),
        row("a", 4, math.nan, served=0, status="no solution (time limit)"),
    ]
    out = summarize(frame([row("b", 0, 1.0), *rows]), metrics=("mean_wait", "missing_metric"))
    a = out["a"]
    assert list(out) == ["b", "a"] and "missing_metric" not in a  # in the order the methods were evaluated
    # only the complete episodes with requests enter the statistics: 2, 4 and the unsolved NaN
    assert a["mean_wait"]["n"] == 2 and a["mean_wait"]["mean"] == 3.0
    assert (a["requests"], a["served"], a["unserved"]) == (2 + 2 + 3 + 0 + 2, 2 + 1 + 1 + 0 + 0, 0 + 1 + 2 + 0 + 2)
    assert a["served_rate"] == pytest.approx(4 / 9)
    assert a["episodes"] == 5
    assert a["episodes_without_solution"] == 1
    assert a["episodes_fully_served"] == 1  # the empty episode served all of nothing, and is not counted
    assert a["episodes_ended_early"] == 1 and a["episodes_without_requests"] == 1
    assert a["ended_early"]["mean_wait"]["n"] == 1 and a["ended_early"]["mean_wait"]["mean"] == 100.0
    assert "missing_metric" not in a["ended_early"]
    assert "ended_early" not in out["b"]
    assert out["b"]["episodes_fully_served"] == 1 and out["b"]["served_rate"] == 1.0


def test_a_metric_no_episode_measured_has_empty_statistics():
    # decision times are not among the columns frame() converts: a method that took no decision has None
    rows = [row("a", e, 1.0, decision_ms=None, ended_early=e == 1) for e in range(3)]
    rows += [row("b", e, 2.0, decision_ms=None) for e in range(3)]
    out = summarize(frame(rows), metrics=("decision_ms",))
    assert out["a"]["decision_ms"]["n"] == 0 and out["a"]["ended_early"]["decision_ms"]["n"] == 0
    versus = compare(frame(rows), "b", metrics=("decision_ms",))["a"]["decision_ms"]
    assert versus["episodes"] == 0 and versus["pct_diff"]["n"] == 0 and math.isnan(versus["diff_ci95"][0])


def test_summarize_of_episodes_without_requests_has_no_rate():
    out = summarize(frame([row("a", 0, math.nan, requests=0, served=0)]), metrics=("mean_wait",))
    assert math.isnan(out["a"]["served_rate"]) and out["a"]["mean_wait"]["n"] == 0
    assert out["a"]["episodes_without_requests"] == 1 and out["a"]["episodes_fully_served"] == 0


def test_paired_differences_pair_by_episode_and_only_same_passengers():
    rows = [
        row("m", 0, 3.0, released=2),
        row("m", 1, 5.0, released=2),
        row("m", 2, 1.0, released=1),  # ended early for m only: other passengers, not paired
        row("m", 3, 2.0, released=2),
        row("m", 4, math.nan, released=2),  # no value: dropped
        row("b", 0, 2.0, released=2),
        row("b", 1, 4.0, released=2),
        row("b", 2, 1.0, released=2),
        row("b", 3, 0.0, released=2),  # a zero baseline has no relative difference
        row("b", 4, 1.0, released=2),
    ]
    rows += [row("b", 9, 1.0, released=2), row("m", 8, 1.0, released=2)]  # episodes one method alone played
    rows = rows[::-1]  # rows in any order (a pool returns them as its chunks finish)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # pairing by episode, not by row order, warns of nothing
        pairs = paired_differences(frame(rows), "m", "b", "mean_wait").sort_index()
    assert pairs.index.tolist() == [0, 1, 3]
    assert pairs["method"].tolist() == [3.0, 5.0, 2.0] and pairs["baseline"].tolist() == [2.0, 4.0, 0.0]
    assert pairs["pct_diff"].tolist()[:2] == pytest.approx([0.5, 0.25]) and math.isnan(pairs["pct_diff"].tolist()[2])
    assert pairs["pct_diff"].dtype == np.float64  # a number column, NaN where the baseline is 0


def test_paired_differences_without_released_pair_every_common_episode():
    rows = [row("m", 0, 3.0), row("m", 1, 1.0), row("b", 0, 2.0), row("b", 1, 2.0), row("b", 2, 9.0)]
    pairs = paired_differences(pd.DataFrame(rows), "m", "b", "mean_wait")
    assert pairs.index.tolist() == [0, 1] and pairs["pct_diff"].tolist() == pytest.approx([0.5, -0.5])


def test_served_counts_over_common_episodes():
    rows = [
        row("m", 0, 1.0, served=1),
        row("m", 1, 1.0, served=2),
        row("m", 9, 1.0, served=0, requests=7),  # no baseline episode 9: left out
        row("b", 0, 1.0, served=2),
        row("b", 1, 1.0, served=1),
    ]
    counts = served_counts(frame(rows), "m", "b")
    assert counts == {
        "served": 3,
        "unserved": 1,
        "baseline_served": 3,
        "baseline_unserved": 1,
        "episodes_serving_fewer": 1,
        "serves_fewer": False,
    }
    fewer = served_counts(frame([row("m", 0, 1.0, served=1), row("b", 0, 1.0, served=2)]), "m", "b")
    assert fewer["serves_fewer"] is True and fewer["episodes_serving_fewer"] == 1
    equal = served_counts(frame([row("m", 0, 1.0), row("b", 0, 1.0)]), "m", "b")
    assert equal["serves_fewer"] is False and equal["episodes_serving_fewer"] == 0


def test_compare_rates_and_counts_on_a_small_table():
    waits_m, waits_b = [1.0, 2.0, 3.0, 4.0], [2.0, 2.0, 2.0, 8.0]
    rows = [row("m", e, w) for e, w in enumerate(waits_m)] + [row("b", e, w) for e, w in enumerate(waits_b)]
    rows += [row("c", e, w) for e, w in enumerate(waits_b)]
    out = compare(frame(rows), "b", metrics=("mean_wait",))
    assert set(out) == {"m", "c"}
    entry = out["m"]["mean_wait"]
    diff = np.array(waits_m) - np.array(waits_b)  # -1, 0, 1, -4
    assert entry["episodes"] == 4
    assert entry["mean_diff"] == pytest.approx(diff.mean())
    assert entry["diff_ci95"] == pytest.approx(describe(diff)["ci95"])
    assert entry["pct_diff"]["mean"] == pytest.approx(np.mean(diff / np.array(waits_b)))
    assert (entry["win_rate"], entry["tie_rate"], entry["loss_rate"]) == (0.5, 0.25, 0.25)
    assert math.isnan(entry["wilcoxon_p"])  # fewer than 10 differing pairs: no test
    assert entry["served"] == 8 and entry["baseline_served"] == 8 and entry["serves_fewer"] is False
    assert out["c"]["mean_wait"]["tie_rate"] == 1.0 and out["c"]["mean_wait"]["mean_diff"] == 0.0


def test_compare_runs_wilcoxon_from_ten_differing_pairs():
    def table(n):
        rows = [row("m", e, 1.0 + e) for e in range(n)] + [row("b", e, 2.0 + 2 * e) for e in range(n)]
        rows += [row("m", 100, 5.0), row("b", 100, 5.0)]  # a tie: left out of the test
        return frame(rows)

    ten = compare(table(10), "b", metrics=("mean_wait",))["m"]["mean_wait"]
    expected = scipy.stats.wilcoxon(-(1.0 + np.arange(10))).pvalue
    assert ten["wilcoxon_p"] == pytest.approx(expected)
    assert math.isnan(compare(table(9), "b", metrics=("mean_wait",))["m"]["mean_wait"]["wilcoxon_p"])


def test_compare_refuses_a_baseline_that_was_not_evaluated():
    with pytest.raises(ValueError, match=r"^baseline 'x' is not among the evaluated methods \['a', 'b'\]$"):
        compare(frame([row("b", 0, 1.0), row("a", 0, 1.0)]), "x")


def test_compare_uses_every_time_metric_by_default():
    rows = [row("m", 0, 1.0), row("b", 0, 2.0)]
    compared = {"mean_wait", "mean_in_vehicle", "end_time", "mean_service", "unserved_rate"}
    assert set(compare(frame(rows), "b")["m"]) == compared
