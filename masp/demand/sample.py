"""A small trip table in the NYC TLC yellow-taxi schema that masp writes itself: a SAMPLE for tests and examples,
drawn at random, not TLC data.

``write_sample(folder)`` writes ``yellow_tripdata_sample.csv`` (the TLC yellow columns a reader needs, one hour of
trips between 12 zones) and ``zones_sample.csv`` (each zone's id and centroid in the unit square, where
``masp.networks.random_network`` places its nodes); masp ships the two as ``masp/data/trips/``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

# The TLC yellow-taxi columns the sample fills (a subset of the published schema, in its order).
COLUMNS = (
    "VendorID",
    "tpep_pickup_datetime",
    "tpep_dropoff_datetime",
    "passenger_count",
    "trip_distance",
    "PULocationID",
    "DOLocationID",
    "fare_amount",
)
ZONES, TRIPS = 12, 120
START = np.datetime64("2026-01-05T08:00:00")


def write_sample(folder: str | Path, seed: int = 0) -> tuple[Path, Path]:
    """Write the sample trip table and its zone table into ``folder``; their paths."""
    rng = np.random.default_rng(seed)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    centroids = rng.random((ZONES, 2)).round(4)
    zones = folder / "zones_sample.csv"
    zones.write_text("LocationID,x,y\n" + "".join(f"{i + 1},{x},{y}\n" for i, (x, y) in enumerate(centroids)))
    pickup = np.sort(rng.integers(0, 3600, TRIPS))
    origin = rng.integers(1, ZONES + 1, TRIPS)
    destination = (origin - 1 + rng.integers(1, ZONES, TRIPS)) % ZONES + 1  # another zone
    miles = np.linalg.norm(centroids[origin - 1] - centroids[destination - 1], axis=1) * 5
    ride = (miles * 240 + 120).astype(int)  # about 15 mph, and two minutes
    rows = []
    for p, r, o, d, m in zip(pickup, ride, origin, destination, miles, strict=True):
        begin, end = START + np.timedelta64(int(p), "s"), START + np.timedelta64(int(p + r), "s")
        fare = round(3.0 + 2.5 * m, 2)
        rows.append(f"2,{_stamp(begin)},{_stamp(end)},1,{m:.2f},{o},{d},{fare}\n")
    trips = folder / "yellow_tripdata_sample.csv"
    trips.write_text(",".join(COLUMNS) + "\n" + "".join(rows))
    return trips, zones


def read_zones(path: str | Path) -> dict[int, tuple[float, float]]:
    """``{LocationID: (x, y)}`` from a zone table of ``LocationID``, ``x``, ``y`` columns (the sample's)."""
    lines = Path(path).read_text().splitlines()
    if not lines or lines[0].split(",") != ["LocationID", "x", "y"]:
        raise ValueError(f"zone table {path}: its header must be LocationID,x,y")
    zones = {}
    for number, line in enumerate(lines[1:], start=2):
        try:
            zone, x, y = line.split(",")
            zones[int(zone)] = (float(x), float(y))
        except ValueError:
            raise ValueError(f"zone table {path}, line {number}: not a LocationID,x,y row: {line!r}") from None
    return zones


def _stamp(moment: np.datetime64) -> str:
    return str(moment).replace("T", " ")
