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


def frame(rows: list[dict]) -> pd.DataFrame:
    df = pd.DataFrame(rows)
    for column in (*TIME_METRICS, "distance", "served", "requests", "released"):
        if column in df:
            df[column] = pd.to_numeric(df[column], errors="coerce")
    if "ended_early" in df:
        df["ended_early"] = df["ended_early"].astype(bool)
    return df


def ended_early(df: pd.DataFrame) -> pd.Series:
    """Rows whose episode ended while some of its requests were still to come (the faithful env ends
    once every request released so far is served): their means are over fewer passengers."""
    return df["ended_early"] if "ended_early" in df else pd.Series(False, index=df.index)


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


def summarize(df: pd.DataFrame, metrics=(*TIME_METRICS, "distance", "decision_ms", "decision_ms_p99")) -> dict:
    """Per method: statistics of each metric over the episodes that ran to their end, the same
    statistics of the early-ended ones apart (under ``ended_early``), and served counts over every
    request of every episode."""
    out = {}
    for method, group in df.groupby("method", sort=False):
        early = ended_early(group)
        complete, cut_short = group[~early], group[early]
        entry = {m: describe(complete[m].to_numpy(float)) for m in metrics if m in group}
        served = group["served"].sum()
        requested = group["requests"].sum()
        entry["served_rate"] = float(served / requested) if requested else math.nan
        entry["episodes"] = len(group)
        entry["episodes_without_solution"] = int(group["status"].str.startswith("no solution").sum())
        entry["episodes_fully_served"] = int((group["served"] == group["requests"]).sum())
        entry["episodes_ended_early"] = len(cut_short)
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


def compare(df: pd.DataFrame, baseline: str, metrics=TIME_METRICS) -> dict:
    """Every method against ``baseline`` on the same episodes: % difference statistics as the paper
    computes them ((A - B) / B per episode, then mean/median/min/max), win/tie/loss rates (lower
    wins) and a paired Wilcoxon signed-rank test."""
    if baseline not in set(df["method"]):
        raise ValueError(f"baseline {baseline!r} is not among the evaluated methods {sorted(set(df['method']))}")
    out = {}
    for method in df["method"].unique():
        if method == baseline:
            continue
        entry = {}
        for metric in metrics:
            pairs = paired_differences(df, method, baseline, metric)
            if pairs.empty:
                continue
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
            }
        out[method] = entry
    return out
