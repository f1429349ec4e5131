"""A finished sweep's results: one row per trial, the settings' means over seeds, and a plot.

``results.csv`` / ``results.json``: per trial its swept values, its evaluation numbers, its timings, where
its model is, and for a failed trial its error. ``settings.csv``: per setting (the swept values other than
the seed) the sweep's metric over its seeds, with a 95% t-interval (``masp.eval.stats.describe``).
``<metric>.png``: that metric against each swept field, one line per setting of the other fields.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from masp.core import strict_json
from masp.eval.stats import describe
from masp.sweep.config import SweepConfig, trial_metrics

TIMINGS = ("train_seconds", "evaluate_seconds", "training_started")


def gather(grid, sweep: SweepConfig) -> list[dict]:
    """One row per trial of Tune's ``ResultGrid``, ordered by the swept values."""
    metrics = [*trial_metrics(sweep.evaluation), *TIMINGS]
    rows = []
    for result in grid:
        reported = result.metrics or {}
        checkpoint = result.checkpoint
        rows.append(
            {
                "trial": Path(result.path).name,
                "status": "error" if result.error else "ok",
                **{name: (result.config or {}).get(name) for name in sweep.fields},
                **{name: reported.get(name, math.nan) for name in metrics},
                "model_folder": checkpoint.path if checkpoint is not None else "",
                "error": _one_line(result.error) if result.error else "",
            }
        )
    rows.sort(key=lambda row: [json.dumps(row[name], default=str) for name in sweep.fields])
    return rows


def _one_line(error: BaseException) -> str:
    """The exception line of a trial's error (Tune's text holds the whole remote traceback before it)."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[-1] if lines else type(error).__name__


def settings(rows: Sequence[dict], fields: Sequence[str], metric: str) -> list[dict]:
    """Per setting of the non-seed ``fields``: ``metric``'s mean and 95% interval over the finished trials' seeds."""
    finished = [row for row in rows if row["status"] == "ok"]
    return _aggregate(finished, [name for name in fields if name != "seed"], metric)


def _aggregate(rows: Sequence[dict], by: Sequence[str], metric: str) -> list[dict]:
    """``metric``'s mean and 95% interval over the rows of each combination of values of ``by``."""
    groups: dict[str, list[dict]] = {}
    for row in rows:
        groups.setdefault(_key(row, by), []).append(row)
    out = []
    for group in groups.values():
        stats = describe(pd.Series([row[metric] for row in group], dtype=float).to_numpy())
        out.append(
            {
                **{name: group[0][name] for name in by},
                "seeds": len(group),
                f"{metric}_n": stats["n"],  # the seeds with a value (mean_service has none where none was served)
                metric: stats["mean"],
                f"{metric}_ci95_low": stats["ci95"][0],
                f"{metric}_ci95_high": stats["ci95"][1],
            }
        )
    return out


def _key(row: dict, names: Sequence[str]) -> str:
    return json.dumps([row[name] for name in names], default=str)


def write_results(rows: list[dict], sweep: SweepConfig, out: Path) -> dict:
    """Write the results files and the plot into ``out``; returns what ``results.json`` holds."""
    failed = [row for row in rows if row["status"] != "ok"]
    finished = [row for row in rows if row["status"] == "ok"]
    sign = 1 if sweep.mode == "min" else -1
    scored = [row for row in finished if not math.isnan(row[sweep.metric])]
    best = min(scored, key=lambda row: sign * row[sweep.metric]) if scored else None
    by_setting = settings(rows, sweep.fields, sweep.metric)
    pd.DataFrame(rows).to_csv(out / "results.csv", index=False)
    pd.DataFrame(by_setting).to_csv(out / "settings.csv", index=False)
    summary = {
        "sweep": sweep.name,
        "metric": sweep.metric,
        "mode": sweep.mode,
        "fields": sweep.fields,
        "trials": rows,
        "settings": by_setting,
        "best": best,
        "failed": failed,
    }
    (out / "results.json").write_text(strict_json.dumps(summary, indent=2, default=str))
    if finished:
        plot_metric(finished, sweep.fields, sweep.metric, out / f"{sweep.metric}.png")
    return summary


def plot_metric(rows: Sequence[dict], fields: Sequence[str], metric: str, png: Path) -> None:
    """``metric`` against each swept field (mean and 95% interval over seeds), one line per setting of the
    other fields; a sweep of seeds alone shows each seed's value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    setting_fields = [name for name in fields if name != "seed"]
    panels = setting_fields or ["seed"]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4), squeeze=False)
    for ax, x_field in zip(axes.flat, panels):
        others = [name for name in setting_fields if name != x_field]
        _plot_panel(ax, rows, x_field, others, metric)
    fig.suptitle(f"{metric}: mean and 95% interval over seeds (dots: single trials)", fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def _plot_panel(ax, rows: Sequence[dict], x_field: str, others: Sequence[str], metric: str) -> None:
    import matplotlib.ticker

    values = sorted({_key(row, [x_field]) for row in rows}, key=lambda key: _sort_key(json.loads(key)[0]))
    numeric = all(_is_number(json.loads(key)[0]) for key in values)
    position = {key: (json.loads(key)[0] if numeric else i) for i, key in enumerate(values)}
    lines: dict[str, list[dict]] = {}
    for row in rows:
        lines.setdefault(_key(row, others), []).append(row)
    for line_rows in lines.values():
        points = _aggregate(line_rows, [x_field], metric)
        xs = [position[_key(point, [x_field])] for point in points]
        means = [point[metric] for point in points]
        below = [mean - point[f"{metric}_ci95_low"] for mean, point in zip(means, points)]
        above = [point[f"{metric}_ci95_high"] - mean for mean, point in zip(means, points)]
        label = ", ".join(f"{name}={_shown(line_rows[0][name])}" for name in others) or None
        drawn = ax.errorbar(xs, means, yerr=[below, above], marker="o", capsize=4, label=label)
        trials = [position[_key(row, [x_field])] for row in line_rows]  # each seed's own value, faint
        ax.scatter(trials, [row[metric] for row in line_rows], color=drawn.lines[0].get_color(), alpha=0.3, s=12)
    if not numeric:
        ax.set_xticks(range(len(values)), [str(json.loads(key)[0]) for key in values])
        ax.set_xlim(-0.5, len(values) - 0.5)
    elif min(position.values()) > 0 and max(position.values()) >= 10 * min(position.values()):
        ax.set_xscale("log")  # learning rates and other scales
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())  # labelled minor ticks overlap
    ax.set_xlabel(x_field)
    ax.set_ylabel(metric)
    ax.grid(alpha=0.3)
    if any(line for line in lines if json.loads(line)):
        ax.legend(fontsize=8)


def _shown(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _sort_key(value):
    return (0, value, "") if _is_number(value) else (1, 0, str(value))
