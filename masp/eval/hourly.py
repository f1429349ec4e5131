"""Per-hour numbers of an evaluated run on a road network, from its passengers' records: ``hourly_plots``.

A passenger counts in the hour it asked for a ride: ``floor(start_hour + request_time * step_seconds / 3600)``,
so hour 6 is 06:00-07:00 when step 0 is at 06:00 (``start_hour=0``: the episode's own hours); with ``minutes``
the periods are that long instead (15: 06:00, 06:15, ...). The hours keep counting past midnight (24, 25, ...)
so that a run over it stays in order; their labels wrap (00:00, 01:00). Per method and period: the requests,
served and abandoned (rejected: they left after waiting too long) per episode, and the mean wait and in-vehicle
minutes of the served among them, pooled over the episodes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from masp.core import validation
from masp.core.outputs import atomic_write

from .maps import hour_label

RECORD_COLUMNS = ("method", "request_time", "pickup_time", "dropoff_time", "status")
COUNTS = ("requests", "served", "abandoned")
MEANS = ("mean_wait_min", "mean_in_vehicle_min")
PANELS = (*COUNTS, *MEANS)
TITLES = {
    "requests": "requests per episode",
    "served": "served per episode",
    "abandoned": "abandoned (rejected) per episode",
    "mean_wait_min": "mean wait of the served (min)",
    "mean_in_vehicle_min": "mean in-vehicle time of the served (min)",
}


def passenger_frame(rows_or_frame: list[dict] | pd.DataFrame) -> tuple[pd.DataFrame, pd.Series]:
    """One row per passenger (``RECORD_COLUMNS``) and the episodes of each method: from the evaluator's rows
    (each a ``method`` and its episode's ``passengers`` records), or a frame of passenger records already (an
    ``episode`` column counts the episodes; without one, one episode per method)."""
    if isinstance(rows_or_frame, pd.DataFrame):
        records = rows_or_frame
        if "method" in records and "episode" in records:
            episodes = records.groupby("method", sort=False)["episode"].nunique()
        else:
            episodes = pd.Series(1, index=pd.unique(records["method"]) if "method" in records else [])
    else:
        missing = next(
            (i for i, row in enumerate(rows_or_frame) if "passengers" not in row or "method" not in row), None
        )
        if missing is not None:
            raise ValueError(f"rows[{missing}] holds no 'method' and 'passengers' records (the env's episode report)")
        records = pd.DataFrame(
            [{**p, "method": row["method"]} for row in rows_or_frame for p in row["passengers"]],
            columns=list(RECORD_COLUMNS),
        )
        episodes = pd.Series([row["method"] for row in rows_or_frame]).value_counts(sort=False)
    absent = [column for column in RECORD_COLUMNS if column not in records]
    if absent:
        raise ValueError(f"passenger records need the column(s) {', '.join(absent)}")
    return records, episodes


def hourly_table(
    rows_or_frame: list[dict] | pd.DataFrame, step_seconds: float, start_hour: float = 0, minutes: int = 60
) -> pd.DataFrame:
    """Per method and period of ``minutes`` (an hour by default; every period from the first request's to the
    last's): ``COUNTS`` per episode and ``MEANS`` over the served, with the period's start (``hour``, in hours of
    the day), its ``clock`` label and the method's ``episodes``."""
    validation.number("step_seconds", step_seconds, 0, open_low=True)
    validation.number("start_hour", start_hour, 0, 24, open_high=True)
    validation.integer("minutes", minutes, 1, 24 * 60)
    records, episodes = passenger_frame(rows_or_frame)
    times = {name: pd.to_numeric(records[name], errors="coerce") for name in RECORD_COLUMNS[1:4]}
    period = np.floor((start_hour * 60 + times["request_time"] * step_seconds / 60) / minutes)
    served = records["status"] == "served"
    per = pd.DataFrame(
        {
            "method": records["method"],
            "hour": period,
            "requests": 1,
            "served": served.astype(int),
            "abandoned": (records["status"] == "abandoned").astype(int),
            "mean_wait_min": (times["pickup_time"] - times["request_time"]).where(served) * step_seconds / 60,
            "mean_in_vehicle_min": (times["dropoff_time"] - times["pickup_time"]).where(served) * step_seconds / 60,
        }
    ).dropna(subset=["hour"])
    methods = list(episodes.index)
    if per.empty:
        return pd.DataFrame(columns=["method", "hour", "clock", "episodes", *PANELS])
    hours = range(int(per["hour"].min()), int(per["hour"].max()) + 1)
    grid = pd.MultiIndex.from_product([methods, hours], names=["method", "hour"])
    grouped = per.astype({"hour": int}).groupby(["method", "hour"])
    table = grouped[list(COUNTS)].sum().join(grouped[list(MEANS)].mean()).reindex(grid)
    table[list(COUNTS)] = table[list(COUNTS)].fillna(0)
    table = table.reset_index()
    table["episodes"] = table["method"].map(episodes).astype(int)
    for column in COUNTS:
        table[column] = table[column] / table["episodes"]
    table["hour"] = table["hour"] * minutes / 60
    table["clock"] = [hour_label(h) for h in table["hour"]]
    return table[["method", "hour", "clock", "episodes", *PANELS]]


def hourly_plots(
    rows_or_frame: list[dict] | pd.DataFrame,
    out: str | Path,
    step_seconds: float,
    start_hour: float = 0,
    minutes: int = 60,
) -> pd.DataFrame:
    """``hourly_table`` written into the folder ``out`` as ``hourly.csv`` and ``hourly.png`` (a panel per number,
    a line per method); returns the table."""
    table = hourly_table(rows_or_frame, step_seconds, start_hour, minutes)
    out = Path(out)
    atomic_write(out / "hourly.csv", lambda tmp: table.to_csv(tmp, index=False))
    atomic_write(out / "hourly.png", lambda tmp: _plot(table, tmp))
    return table


def _plot(table: pd.DataFrame, png: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    columns = 3
    figure = Figure(figsize=(4.2 * columns, 3.3 * math.ceil(len(PANELS) / columns)))
    FigureCanvasAgg(figure)
    axes = figure.subplots(math.ceil(len(PANELS) / columns), columns, squeeze=False).ravel()
    hours = sorted(table["hour"].unique())
    labels = {h: hour_label(h) for h in hours}
    for ax, panel in zip(axes, PANELS):
        for method, rows in table.groupby("method", sort=False):
            ax.plot(rows["hour"], rows[panel], marker="o", ms=3, label=str(method))
        ax.set_title(TITLES[panel], fontsize=10)
        ax.set_xticks(hours, [labels[h] for h in hours], rotation=45 if len(hours) > 6 else 0, fontsize=8)
        ax.grid(alpha=0.3)
    if table["method"].nunique():
        axes[0].legend(fontsize=8)
    for ax in axes[len(PANELS) :]:  # the panels left over
        ax.set_visible(False)
    figure.suptitle("By the time of the requests (when a passenger asked for a ride)")
    figure.tight_layout()
    figure.savefig(png, dpi=100, format="png")
