"""Write an evaluation to disk: per-episode CSV, JSON summary, the paper's Tables 2-5 (CSV and
Markdown), Figures 3-5 (per-episode % difference against cumulative passenger trip distance, with
the least-squares line and R²) and box plots of the metrics per method."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd

from masp.core import strict_json

from .stats import (
    LABELS,
    TIME_METRICS,
    compare,
    describe,
    ended_early,
    frame,
    paired_differences,
    summarize,
    without_requests,
)

FIGURE_METRICS = (("mean_wait", 3), ("mean_in_vehicle", 4), ("end_time", 5))
STATISTICS = ("mean", "median", "min", "max")  # the rows of the paper's Tables 4 and 5


def markdown_table(df: pd.DataFrame, floatfmt: str = ".2f") -> str:
    def cell(value) -> str:
        if isinstance(value, float):
            return "" if math.isnan(value) else format(value, floatfmt)
        return str(value)

    header = "| " + " | ".join(str(c) for c in df.columns) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([header, rule, *body])


def _write_table(df: pd.DataFrame, out: Path, name: str, title: str, floatfmt: str = ".2f") -> str:
    df.to_csv(out / f"{name}.csv", index=False)
    text = f"### {title}\n\n{markdown_table(df, floatfmt)}\n"
    (out / f"{name}.md").write_text(text)
    return text


def trip_distance(df: pd.DataFrame) -> pd.DataFrame:
    """Cumulative and mean passenger trip distance per episode (the same demand for every method)."""
    per_episode = df.groupby("episode").agg(
        cumulative=("cumulative_trip_distance", "max"), requests=("requests", "max")
    )
    per_episode["average"] = per_episode["cumulative"] / per_episode["requests"]
    return per_episode


def _statistics(columns: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Mean, median, min and max of each column, ignoring NaN (all NaN for a column with no values)."""
    described = {name: describe(values) for name, values in columns.items()}
    return {statistic: {name: d[statistic] for name, d in described.items()} for statistic in STATISTICS}


def served_fewer(served: int, baseline_served: int, baseline: str) -> str:
    """The note beside a time metric whose method served fewer passengers than the one it is compared with:
    its means are over fewer passengers, so they can look better by stranding the hardest ones."""
    return f"served {baseline_served - served} fewer than {baseline}" if served < baseline_served else ""


def _served_beside(df: pd.DataFrame, method: str, baseline: str) -> pd.DataFrame:
    """Per episode: the method's served passengers minus the baseline's, and the note where it is below."""
    a = df[df["method"] == method].set_index("episode")["served"]
    b = df[df["method"] == baseline].set_index("episode")["served"].reindex(a.index)
    notes = [served_fewer(x, y, baseline) for x, y in zip(a, b)]
    return pd.DataFrame({"served - baseline": a - b, "note": notes}, index=a.index)


def paper_tables(df: pd.DataFrame, method: str, baseline: str, out: Path) -> str:
    """Tables 2-5 of the paper with ``method`` in the DRL columns and ``baseline`` in the DARP ones, each
    with the served and unserved passengers beside the means over served passengers."""
    trips = trip_distance(df)
    served = _served_beside(df, method, baseline)
    columns = {**{m: LABELS[m] for m in TIME_METRICS}, "served": "served", "unserved": "unserved"}
    a = df[df["method"] == method].set_index("episode")[list(columns)].rename(columns=columns)
    b = df[df["method"] == baseline].set_index("episode")[list(columns)].rename(columns=columns)
    table2 = pd.concat({method: a, baseline: b}, axis=1)
    table2.columns = [f"{m} {c}" for m, c in table2.columns]
    table2 = table2.join(served["note"]).reset_index()
    table2["episode"] += 1

    pct = pd.DataFrame(
        {f"% diff {LABELS[m]}": 100 * paired_differences(df, method, baseline, m)["pct_diff"] for m in TIME_METRICS}
    )
    trips = trips[["cumulative", "average"]].rename(
        columns={"cumulative": "cumulative trip distance", "average": "avg trip distance"}
    )
    table3 = pct.join(trips).join(served).reset_index()
    table3["episode"] += 1

    complete = df[~ended_early(df) & ~without_requests(df)]
    table4 = pd.DataFrame(
        [
            {"method": name, "statistic": statistic, **values}
            for name in df["method"].unique()
            for statistic, values in _statistics(
                {columns[m]: complete[complete["method"] == name][m].to_numpy(float) for m in columns}
            ).items()
        ]
    )
    numeric = table3.drop(columns=["episode", "avg trip distance", "note"])
    table5 = pd.DataFrame(
        [
            {"statistic": statistic, **values}
            for statistic, values in _statistics({c: numeric[c].to_numpy(float) for c in numeric}).items()
        ]
    )

    texts = [
        _write_table(table2, out, "table2_episodes", f"Table 2: per-episode metrics, {method} vs {baseline}"),
        _write_table(
            table3,
            out,
            "table3_pct_difference",
            f"Table 3: % difference ({method} - {baseline}) / {baseline}, and trip distance",
            ".1f",
        ),
        _write_table(table4, out, "table4_statistics", "Table 4: mean, median, min and max per method"),
        _write_table(
            table5,
            out,
            "table5_pct_difference_statistics",
            f"Table 5: statistics of the % differences against {baseline}",
            ".1f",
        ),
    ]
    return "\n".join(texts)


def paper_figures(df: pd.DataFrame, method: str, baseline: str, out: Path) -> dict:
    """Figures 3-5; returns the R² of each fit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trips = trip_distance(df)["cumulative"]
    fits = {}
    for metric, number in FIGURE_METRICS:
        pct = 100 * paired_differences(df, method, baseline, metric)["pct_diff"]
        data = pd.concat({"x": trips, "y": pct}, axis=1).dropna()
        fig, ax = plt.subplots(figsize=(6, 4.2))
        ax.scatter(data["x"], data["y"], s=18, alpha=0.7, color="#1f77b4")
        r2 = math.nan
        if len(data) >= 3 and data["x"].nunique() > 1:
            slope, intercept = np.polyfit(data["x"], data["y"], 1)
            fitted = slope * data["x"] + intercept
            total = ((data["y"] - data["y"].mean()) ** 2).sum()
            r2 = float(1 - ((data["y"] - fitted) ** 2).sum() / total) if total > 0 else math.nan
            xs = np.linspace(data["x"].min(), data["x"].max(), 50)
            label = f"y = {slope:.2f}x + {intercept:.1f}, R² = {r2:.3f}"
            ax.plot(xs, slope * xs + intercept, color="#d62728", label=label)
            ax.legend(loc="best", fontsize=8)
        ax.axhline(0, color="grey", lw=0.8)
        ax.set_xlabel("cumulative passenger trip distance")
        ax.set_ylabel(f"% difference of {LABELS[metric]}")
        ax.set_title(f"Figure {number}: {LABELS[metric]}, {method} vs {baseline}")
        fig.tight_layout()
        fig.savefig(out / f"figure{number}_{metric}_vs_trip_distance.png", dpi=120)
        plt.close(fig)
        fits[f"figure{number}_{metric}_r2"] = r2
    return fits


def box_plots(df: pd.DataFrame, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(df["method"].unique())
    fig, axes = plt.subplots(1, len(TIME_METRICS), figsize=(4 * len(TIME_METRICS), 4.5))
    for ax, metric in zip(axes, TIME_METRICS):
        data = [df[df["method"] == m][metric].dropna().to_numpy(float) for m in methods]
        ax.boxplot(data, showmeans=True)
        ax.set_xticks(range(1, len(methods) + 1), methods, rotation=35, ha="right", fontsize=8)
        ax.set_title(LABELS[metric])
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"Per-episode metrics over {df['episode'].nunique()} episodes (lower is better)")
    fig.tight_layout()
    fig.savefig(out / "boxplots.png", dpi=110)
    plt.close(fig)


def results_table(summary: dict, paired: dict | None = None, baseline: str | None = None) -> pd.DataFrame:
    """One row per method: mean W, IV, W+IV, end time (with 95% CI half-widths) over the episodes that
    ran to their end and had requests, the passengers served and unserved over every request, how many
    episodes ended early or had no requests, the wall milliseconds per decision (mean, and the mean over
    episodes of each one's 99th percentile), and given the ``paired`` comparisons, a note where a method
    served fewer passengers than ``baseline``."""
    rows = []
    for method, entry in summary.items():
        row = {"method": method}
        for metric in ("mean_wait", "mean_in_vehicle", "mean_service", "end_time"):
            d = entry[metric]
            row[LABELS[metric]] = d["mean"]
            row[f"±{LABELS[metric]}"] = (d["ci95"][1] - d["mean"]) if not math.isnan(d["mean"]) else math.nan
        row["served"], row["unserved"] = entry["served"], entry["unserved"]
        row["served %"] = 100 * entry["served_rate"]
        row["episodes"] = entry["episodes"]
        row["ended early"] = entry["episodes_ended_early"]
        row["no requests"] = entry["episodes_without_requests"]
        if "decision_ms" in entry:
            row["ms / decision"] = entry["decision_ms"]["mean"]
            row["p99 ms"] = entry["decision_ms_p99"]["mean"]
        if paired:
            counts = paired.get(method, {}).get("mean_service")
            row["note"] = served_fewer(counts["served"], counts["baseline_served"], baseline) if counts else ""
        rows.append(row)
    return pd.DataFrame(rows)


# The transport table's columns from the summary's statistics: (metric, label, scale)
_TRANSPORT_COLUMNS = (
    ("abandoned", "rejected / episode", 1),
    ("mean_wait", "W", 1),
    ("mean_in_vehicle", "IV", 1),
    ("mean_service", "W+IV", 1),
    ("mean_detour", "detour", 1),
    ("mean_occupancy", "occupancy", 1),
    ("empty_share", "empty driving %", 100),
)


def transport_table(summary: dict, paired: dict | None = None) -> pd.DataFrame:
    """One row per method, what transport studies report: the share of every request served, the rejected
    (left after waiting ``max_wait``) per episode, W, IV and W+IV of the served (steps), their ride over the trip's
    shortest time (detour), the passengers on board per vehicle (occupancy), the share of the driving done with
    nobody on board, the paired difference of the unserved share to the baseline (95% CI) and ms per decision."""
    rows = []
    for method, entry in summary.items():
        row = {"method": method, "served %": 100 * entry["served_rate"]}
        for metric, label, scale in _TRANSPORT_COLUMNS:
            row[label] = scale * entry[metric]["mean"] if metric in entry else math.nan
        unserved = (paired or {}).get(method, {}).get("unserved_rate")
        row["unserved % - baseline, paired (95% CI)"] = (
            _number(
                unserved["mean_diff"],
                f"{100 * unserved['mean_diff']:+.2f} ({100 * unserved['diff_ci95'][0]:+.2f}"
                f" .. {100 * unserved['diff_ci95'][1]:+.2f})",
            )
            if unserved
            else ""
        )
        if "decision_ms" in entry:
            row["ms / decision"], row["p99 ms"] = entry["decision_ms"]["mean"], entry["decision_ms_p99"]["mean"]
        rows.append(row)
    return pd.DataFrame(rows)


def console_table(summary: dict):
    """The results at a glance for a terminal (a ``rich`` table that fits 80 columns): per method W+IV with
    its 95% CI half-width, the passengers served and unserved, the paired W+IV difference to the baseline
    (``!`` where the method served fewer passengers than the baseline) and ms per decision. The files hold
    every column."""
    from rich import box
    from rich.table import Table

    baseline = summary["baseline"]
    episodes = next(iter(summary["methods"].values()))["episodes"]
    fewer = any(entry.get("mean_service", {}).get("serves_fewer") for entry in summary["paired"].values())
    table = Table(
        title=f"Mean W+IV over served passengers, {episodes} episode(s); Δ: paired, minus {baseline}",
        caption=f"! served fewer passengers than {baseline}" if fewer else None,
        box=box.SIMPLE_HEAD,
        pad_edge=False,
    )
    for name in ("method", "W+IV ± 95% CI", "served", "unserved", "Δ W+IV", "ms/decision"):
        table.add_column(name, justify="left" if name == "method" else "right", overflow="fold")
    for method, entry in summary["methods"].items():
        service = entry["mean_service"]
        ms = entry.get("decision_ms", {}).get("mean", math.nan)
        table.add_row(
            method,
            _number(service["mean"], f"{service['mean']:.2f} ± {service['ci95'][1] - service['mean']:.2f}"),
            str(entry["served"]),
            str(entry["unserved"]),
            _versus(summary["paired"].get(method, {}).get("mean_service")),
            _number(ms, f"{ms:.3g}" if ms < 100 else f"{ms:,.0f}"),
        )
    return table


def _number(value: float, text: str) -> str:
    return "-" if math.isnan(value) else text


def _versus(paired: dict | None) -> str:
    """The paired W+IV difference to the baseline, flagged where the method served fewer passengers."""
    if paired is None:
        return ""
    flag = " !" if paired["serves_fewer"] else ""
    return _number(paired["mean_diff"], f"{paired['mean_diff']:+.2f}") + flag


def print_results(summary: dict, console=None):
    """Print :func:`console_table` and the episodes the means leave out, on ``console`` (default: a new
    ``rich`` Console, as wide as the terminal); returns the console."""
    from rich.console import Console

    console = console or Console(highlight=False)
    console.print(console_table(summary))
    for method, entry in summary["methods"].items():
        apart = [
            f"{entry[key]} {what}"
            for key, what in (("episodes_ended_early", "ended early"), ("episodes_without_requests", "had no requests"))
            if entry[key]
        ]
        if apart:
            console.print(f"{method}: {', '.join(apart)} (counted apart, not in the means)", markup=False)
    return console


def write_report(
    rows: list[dict],
    out: str | Path,
    *,
    baseline: str | None = None,
    subject: str | None = None,
    meta: dict | None = None,
    clock: tuple[float, float] | None = None,
) -> dict:
    """Write everything into ``out``; returns the JSON summary. ``subject`` vs ``baseline`` fill the paper
    tables (defaults: the first method against the last). Writing into ``masp.core.outputs.replacing_folder``
    keeps a folder from ever holding parts of two runs. Rows that hold their ``passengers`` (the evaluator's
    ``keep_passengers``) give, with the ``clock`` of their steps (seconds a step, the hour at step 0), the
    numbers per quarter hour of the requests (``masp.eval.hourly``)."""
    if not rows:
        raise ValueError("no episodes to report")
    records = [{"method": row["method"], "passengers": row["passengers"]} for row in rows if "passengers" in row]
    df = frame([{key: value for key, value in row.items() if key != "passengers"} for row in rows])
    methods = list(df["method"].unique())
    baseline = baseline or methods[-1]
    subject = subject or methods[0]
    for name in (baseline, subject):
        if name not in methods:
            raise ValueError(f"{name!r} is not among the evaluated methods {methods}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    df.to_csv(out / "episodes.csv", index=False)
    summary = {
        "meta": meta or {},
        "methods": summarize(df),
        "baseline": baseline,
        "subject": subject,  # the paper-style tables' and figures' method, against the baseline
        "paired": compare(df, baseline) if len(methods) > 1 else {},
    }
    table = results_table(summary["methods"], summary["paired"], baseline)
    _write_table(
        table,
        out,
        "results",
        f"Mean over {df['episode'].nunique()} episodes (± = 95% CI half-width; means are over served passengers; "
        "episodes that ended before all their requests were released, or had none, are counted apart)",
    )
    if subject != baseline:
        tables_md = paper_tables(df, subject, baseline, out)
        summary["figures"] = paper_figures(df, subject, baseline, out)
        (out / "paper_tables.md").write_text(tables_md)
    _write_table(
        transport_table(summary["methods"], summary["paired"]),
        out,
        "transport",
        "What transport studies report (means over episodes; W, IV in steps, of the served passengers)",
    )
    if clock is not None and records:
        from .hourly import hourly_plots

        hourly_plots(records, out, *clock, minutes=15)
    box_plots(df, out)
    (out / "summary.json").write_text(strict_json.dumps(summary, indent=2, default=_json_default))
    return summary


def _json_default(value):
    if dataclasses.is_dataclass(value) and not isinstance(value, type):  # a MethodSpec with its options
        return dataclasses.asdict(value)
    raise TypeError(f"cannot serialise {type(value).__name__}")
