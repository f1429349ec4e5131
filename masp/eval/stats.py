"""Summaries and paired comparisons of per-episode rows (lower is better for every time metric)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

TIME_METRICS = ("mean_wait", "mean_in_vehicle", "end_time", "mean_service")
LABELS = {
    "mean_wait": "W",
    "mean_in_vehicle": "IV",
    "end_time": "end time",
    "mean_service": "W+IV",
    "distance": "distance",
    "served": "served",
}
PASSENGER_COUNTS = ("requests", "served", "unserved")  # shown beside every W+IV: means are over served passengers
# What transport studies report beside the times (the env's metrics, and two shares made of them per episode):
# the unserved share of every request (lower is better, so it is compared as the times are), the rejected (left
# after waiting max_wait), the ride over the trip's shortest time, seats taken, the driving with nobody on board.
TRANSPORT_METRICS = ("unserved_rate", "abandoned", "mean_detour", "mean_occupancy", "empty_share")


def frame(rows: list[dict]) -> pd.DataFrame:
    df = pd.DataFrame(rows)
    for column in (*TIME_METRICS, "distance", *PASSENGER_COUNTS, "released"):
        if column in df:
            df[column] = pd.to_numeric(df[column], errors="coerce")
    if "ended_early" in df:
        df["ended_early"] = df["ended_early"].astype(bool)
    if "unserved" not in df:  # rows written before every row held it
        df["unserved"] = df["requests"] - df["served"]
    df["unserved_rate"] = df["unserved"] / df["requests"].where(df["requests"] > 0)
    if "empty_distance" in df:
        df["empty_share"] = pd.to_numeric(df["empty_distance"]) / pd.to_numeric(df["distance"]).where(
            df["distance"] > 0
        )
    return df


def ended_early(df: pd.DataFrame) -> pd.Series:
    """Rows whose episode ended while some of its requests were still to come (the faithful env ends
    once every request released so far is served): their means are over fewer passengers."""
    return df["ended_early"] if "ended_early" in df else pd.Series(False, index=df.index)


def without_requests(df: pd.DataFrame) -> pd.Series:
    """Rows whose episode had no request at all (a low Poisson rate, an empty scenario): valid episodes
    with no passenger time to average, counted apart like the early-ended ones."""
    return df["requests"] == 0


def describe(values: np.ndarray) -> dict:
    """Mean, median, min, max, std and a 95% t-interval of the mean, ignoring NaN."""
    values = values[~np.isnan(values)]
    n = len(values)
    if n == 0:
        return {
            "n": 0,
            "mean": math.nan,
            "median": math.nan,
            "min": math.nan,
            "max": math.nan,
            "std": math.nan,
            "ci95": [math.nan, math.nan],
        }
    mean = float(values.mean())
    std = float(values.std(ddof=1)) if n > 1 else 0.0
    half = float(stats.t.ppf(0.975, n - 1) * std / math.sqrt(n)) if n > 1 else 0.0
    return {
        "n": n,
        "mean": mean,
        "median": float(np.median(values)),
        "min": float(values.min()),
        "max": float(values.max()),
        "std": std,
        "ci95": [mean - half, mean + half],
    }


def summarize(
    df: pd.DataFrame, metrics=(*TIME_METRICS, "distance", *TRANSPORT_METRICS, "decision_ms", "decision_ms_p99")
) -> dict:
    """Per method: statistics of each metric over the episodes that ran to their end and had requests,
    the same statistics of the early-ended ones apart (under ``ended_early``), the episodes without
    requests counted apart, and served and unserved counts over every request of every episode."""
    out = {}
    for method, group in df.groupby("method", sort=False):
        early, empty = ended_early(group), without_requests(group)
        complete, cut_short = group[~early & ~empty], group[early]
        entry = {m: describe(complete[m].to_numpy(float)) for m in metrics if m in group}
        served = int(group["served"].sum())
        requested = int(group["requests"].sum())
        entry["requests"], entry["served"], entry["unserved"] = requested, served, int(group["unserved"].sum())
        entry["served_rate"] = served / requested if requested else math.nan
        entry["episodes"] = len(group)
        entry["episodes_without_solution"] = int(group["status"].str.startswith("no solution").sum())
        entry["episodes_fully_served"] = int(((group["served"] == group["requests"]) & ~empty).sum())
        entry["episodes_ended_early"] = len(cut_short)
        entry["episodes_without_requests"] = int(empty.sum())
        if len(cut_short):
            entry["ended_early"] = {m: describe(cut_short[m].to_numpy(float)) for m in metrics if m in group}
        out[method] = entry
    return out


def paired_differences(df: pd.DataFrame, method: str, baseline: str, metric: str) -> pd.DataFrame:
    """Per episode: the method's value, the baseline's, and the paper's (A - B) / B.

    An episode is paired only where both methods saw the same passengers: one that ended early for
    one method (fewer requests released) and not for the other is left out."""
    a = df[df["method"] == method].set_index("episode")
    b = df[df["method"] == baseline].set_index("episode")
    joined = pd.concat({"method": a[metric], "baseline": b[metric]}, axis=1)
    if "released" in df:
        index = joined.index
        joined = joined[a["released"].reindex(index).eq(b["released"].reindex(index))]
    joined = joined.dropna()
    joined["pct_diff"] = (joined["method"] - joined["baseline"]) / joined["baseline"].replace(0, np.nan)
    return joined


def served_counts(df: pd.DataFrame, method: str, baseline: str) -> dict:
    """Served and unserved passengers of ``method`` and ``baseline`` over the episodes both played, and
    whether the method served fewer (``serves_fewer``; per episode: ``episodes_serving_fewer``). A time
    metric is a mean over served passengers only, so stranding a passenger can make it look better."""
    a = df[df["method"] == method].set_index("episode")
    b = df[df["method"] == baseline].set_index("episode")
    common = a.index.intersection(b.index)
    a, b = a.loc[common], b.loc[common]
    counts = {
        "served": int(a["served"].sum()),
        "unserved": int(a["unserved"].sum()),
        "baseline_served": int(b["served"].sum()),
        "baseline_unserved": int(b["unserved"].sum()),
        "episodes_serving_fewer": int((a["served"] < b["served"]).sum()),
    }
    counts["serves_fewer"] = counts["served"] < counts["baseline_served"]
    return counts


def compare(df: pd.DataFrame, baseline: str, metrics=(*TIME_METRICS, "unserved_rate")) -> dict:
    """Every method against ``baseline`` on the same episodes: % difference statistics as the paper
    computes them ((A - B) / B per episode, then mean/median/min/max), win/tie/loss rates (lower
    wins), a paired Wilcoxon signed-rank test, and beside each metric the passengers both served
    (``served_counts``)."""
    if baseline not in set(df["method"]):
        raise ValueError(f"baseline {baseline!r} is not among the evaluated methods {sorted(set(df['method']))}")
    out = {}
    for method in df["method"].unique():
        if method == baseline:
            continue
        entry = {}
        counts = served_counts(df, method, baseline)
        for metric in metrics:
            pairs = paired_differences(df, method, baseline, metric)  # none: NaN statistics, counts still shown
            diff = pairs["method"] - pairs["baseline"]
            pct = pairs["pct_diff"].to_numpy(float)
            nonzero = diff[diff != 0]
            p_value = float(stats.wilcoxon(nonzero).pvalue) if len(nonzero) >= 10 else math.nan
            entry[metric] = {
                "episodes": len(pairs),
                "pct_diff": describe(pct),
                "mean_diff": float(diff.mean()),
                "diff_ci95": describe(diff.to_numpy(float))["ci95"],
                "win_rate": float((diff < 0).mean()),
                "tie_rate": float((diff == 0).mean()),
                "loss_rate": float((diff > 0).mean()),
                "wilcoxon_p": p_value,
                **counts,
            }
        out[method] = entry
    return out
