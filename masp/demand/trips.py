"""Requests from a trip table: when each trip was asked for and where it went, snapped to a road network's nodes.

``read_trips(path, network)`` reads a CSV or Parquet table in the NYC TLC trip-record schemas or a plain one:

============================  =====================================================================================
what                          columns (the first present is read)
============================  =====================================================================================
request time                  ``tpep_pickup_datetime`` (yellow), ``lpep_pickup_datetime`` (green), ``pickup_datetime``,
                              ``request_time`` (ISO 8601 datetimes, or seconds as numbers)
origin and destination        zone ids ``PULocationID`` and ``DOLocationID`` (the TLC schema since 2016-07) looked up in
                              ``zones`` {zone id: (x, y)}; else coordinates ``pickup_longitude``, ``pickup_latitude``,
                              ``dropoff_longitude``, ``dropoff_latitude`` (the older TLC schema), or ``origin_x``,
                              ``origin_y``, ``destination_x``, ``destination_y``
============================  =====================================================================================

Coordinates (and zone places) are turned into the network's by ``project`` (for instance the projection an
OpenStreetMap network was built with; none: already the network's) and snapped to the nearest node by a KD-tree
(scipy's ``cKDTree``). The trips in the window ``[start, start + hours)`` are kept (``start``: the earliest request,
when not given), each with probability ``fraction`` (a seeded draw, so the same arguments give the same requests);
a trip whose two ends snap to one node is dropped, as no request starts where it ends. Each count is reported.

A row that cannot be read (a time that does not parse, a place that is missing or not a number, a zone id not in
``zones``) is refused in one line naming its line of the file (the header is line 1) and the column.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from masp.core import validation
from masp.core.validation import Limit
from masp.networks import RoadNetwork

TIME_COLUMNS = ("tpep_pickup_datetime", "lpep_pickup_datetime", "pickup_datetime", "request_time")
ZONE_COLUMNS = ("PULocationID", "DOLocationID")
POINT_COLUMNS = (
    ("pickup_longitude", "pickup_latitude", "dropoff_longitude", "dropoff_latitude"),
    ("origin_x", "origin_y", "destination_x", "destination_y"),
)
TRIP_FILE_BYTES = Limit(2 * 1024**3, "bytes of one trip table")
SUFFIXES = (".csv", ".parquet")

Project = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Trips:
    """The requests a table gives, by request time: ``request_step`` [R] (steps from ``start``, sorted),
    ``origin`` and ``destination`` [R] node ids; and how many rows went where."""

    request_step: np.ndarray
    origin: np.ndarray
    destination: np.ndarray
    start: Any  # the window's start: a pandas Timestamp, or seconds for a numeric request_time
    step_seconds: float
    rows: int  # rows in the file
    in_window: int  # of them, requested in the window
    sampled: int  # of those, drawn by the fraction
    same_node: int  # of those, dropped: both ends at one node

    def __len__(self) -> int:
        return len(self.request_step)


def read_trips(
    path: str | Path,
    network: RoadNetwork,
    *,
    step_seconds: float = 30.0,
    start: Any = None,
    hours: float | None = None,
    fraction: float = 1.0,
    seed: int = 0,
    zones: Mapping[int, tuple[float, float]] | None = None,
    project: Project | None = None,
) -> Trips:
    """The requests of the trip table at ``path`` on ``network`` (see the module)."""
    path = _checked_file(path)
    if not isinstance(network, RoadNetwork):
        validation.fail("network", "a masp.networks.RoadNetwork", type(network).__name__)
    validation.number("step_seconds", step_seconds, 0, open_low=True)
    validation.number("hours", hours, 0, open_low=True, optional=True)
    validation.number("fraction", fraction, 0, 1, open_low=True)
    validation.seed("seed", seed)
    table = _table(path)
    seconds, base = _times(table, path, start)
    ox, oy, dx, dy = _places(table, path, zones)
    if project is not None:
        (ox, oy), (dx, dy) = project(ox, oy), project(dx, dy)
    keep = seconds >= 0
    if hours is not None:
        keep &= seconds < hours * 3600
    in_window = int(keep.sum())
    keep &= np.random.default_rng(seed).random(len(keep)) < fraction
    sampled = int(keep.sum())
    origin, destination = _snap(network, ox[keep], oy[keep]), _snap(network, dx[keep], dy[keep])
    steps = np.floor(seconds[keep] / step_seconds).astype(np.int64)
    distinct = origin != destination
    order = np.argsort(steps[distinct], kind="stable")  # by request time, the file's order on ties
    return Trips(
        request_step=steps[distinct][order],
        origin=origin[distinct][order],
        destination=destination[distinct][order],
        start=base,
        step_seconds=float(step_seconds),
        rows=len(table),
        in_window=in_window,
        sampled=sampled,
        same_node=int((~distinct).sum()),
    )


def _checked_file(path: str | Path) -> Path:
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        validation.fail("trip table", f"a {' or '.join(SUFFIXES)} file", str(path))
    if not path.is_file():
        raise ValueError(f"trip table {path}: no such file")
    size = path.stat().st_size
    if size > TRIP_FILE_BYTES.value:
        raise ValueError(f"trip table {path}: {size} bytes, over masp's limit of {TRIP_FILE_BYTES.value} bytes")
    return path


def _table(path: Path):
    import pandas as pd

    if path.suffix.lower() == ".csv":
        return pd.read_csv(path, dtype=str, keep_default_na=False)  # every cell as text: parsed, checked below
    return pd.read_parquet(path)


def _line(path: Path, row: int) -> str:
    """Where row ``row`` (0-based, of the data) is: its line of a CSV (the header is line 1), else its row."""
    return f"{path}, line {row + 2}" if path.suffix.lower() == ".csv" else f"{path}, row {row}"


def _column(table, names: tuple[str, ...], path: Path, what: str) -> str:
    found = [name for name in names if name in table.columns]
    if not found:
        raise ValueError(f"trip table {path}: no {what} column (one of {', '.join(names)})")
    return found[0]


def _times(table, path: Path, start: Any) -> tuple[np.ndarray, Any]:
    """Seconds of every request from the window's start, and that start (``start``, else the earliest)."""
    import pandas as pd

    name = _column(table, TIME_COLUMNS, path, "request time")
    column = table[name]
    if not pd.api.types.is_datetime64_any_dtype(column):  # a Parquet file may hold datetimes already
        numeric = pd.to_numeric(column, errors="coerce")
        if len(column) and not np.isnan(numeric.iloc[0]):  # seconds, as the first row says
            seconds = numeric.to_numpy(float)
            bad = np.flatnonzero(~np.isfinite(seconds))
            if len(bad):
                _refuse(path, int(bad[0]), name, column)
            base = (float(seconds.min()) if len(seconds) else 0.0) if start is None else float(start)
            return seconds - base, base
        column = pd.to_datetime(column, errors="coerce", format="ISO8601")  # as the TLC files write them
    bad = np.flatnonzero(column.isna().to_numpy())
    if len(bad):
        _refuse(path, int(bad[0]), name, table[name])
    base = column.min() if start is None else pd.Timestamp(start)
    return (column - base).dt.total_seconds().to_numpy(float), base


def _places(table, path: Path, zones: Mapping[int, tuple[float, float]] | None):
    """(origin x, origin y, destination x, destination y) of every trip, each [R] float64."""
    if all(name in table.columns for name in ZONE_COLUMNS):
        if zones is None:
            raise ValueError(f"trip table {path}: its places are zone ids ({', '.join(ZONE_COLUMNS)}): give zones")
        return (*_zone_points(table, path, ZONE_COLUMNS[0], zones), *_zone_points(table, path, ZONE_COLUMNS[1], zones))
    for names in POINT_COLUMNS:
        if all(name in table.columns for name in names):
            return tuple(_numbers(table, path, name) for name in names)
    known = ", ".join(ZONE_COLUMNS + tuple(name for names in POINT_COLUMNS for name in names))
    raise ValueError(f"trip table {path}: no origin and destination columns (zone ids or coordinates: {known})")


def _numbers(table, path: Path, name: str) -> np.ndarray:
    import pandas as pd

    values = pd.to_numeric(table[name], errors="coerce").to_numpy(float)
    bad = np.flatnonzero(~np.isfinite(values))
    if len(bad):
        _refuse(path, int(bad[0]), name, table[name])
    return values


def _zone_points(table, path: Path, name: str, zones: Mapping[int, tuple[float, float]]):
    ids = _numbers(table, path, name)
    known = np.array(sorted(zones), dtype=float)
    where = np.minimum(np.searchsorted(known, ids), max(len(known) - 1, 0))
    missing = np.flatnonzero(known[where] != ids) if len(known) else np.arange(len(ids))
    if len(missing):
        row = int(missing[0])
        raise ValueError(f"{_line(path, row)}: {name} {table[name].iloc[row]!r} is not a zone of the zones given")
    points = np.array([zones[int(z)] for z in known], dtype=float).reshape(-1, 2)[where]
    return points[:, 0], points[:, 1]


def _refuse(path: Path, row: int, name: str, column) -> None:
    raise ValueError(f"{_line(path, row)}: {name} {column.iloc[row]!r} is not a readable value")


def _snap(network: RoadNetwork, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The node nearest each point (scipy's KD-tree over the network's coordinates)."""
    from scipy.spatial import cKDTree

    if not len(x):
        return np.zeros(0, np.int64)
    return cKDTree(network.coordinates).query(np.stack([x, y], 1))[1].astype(np.int64)
