"""Reader for the Cordeau dial-a-ride benchmark files (see masp/data/darp/README.md).

Two layouts exist and are told apart by the number of node lines:

* Cordeau (2006) 'a'/'b' sets: header ``K n T Q L`` and 2n + 2 node lines; node 0 is the start
  depot, 1..n the pickups, n + i the drop-off of request i and 2n + 1 the end depot.
* Cordeau & Laporte (2003) ``pr`` set: header ``K 2n T Q L`` (the second field counts nodes) and
  2n + 1 node lines, no end-depot line: routes start and end at node 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from masp.core import validation

# What each field must hold; every value must also be finite (a nan ride limit would read as "no limit").
_POSITIVE_INTEGER, _INTEGER, _NON_NEGATIVE, _NUMBER = "positive integer", "integer", "non-negative number", "number"
_HEADER_FIELDS = {
    "vehicles": _POSITIVE_INTEGER,
    "requests": _POSITIVE_INTEGER,
    "max_route_duration": _NON_NEGATIVE,
    "capacity": _POSITIVE_INTEGER,
    "max_ride_time": _NON_NEGATIVE,
}
_NODE_FIELDS = {
    "id": _INTEGER,
    "x": _NUMBER,
    "y": _NUMBER,
    "service_time": _NON_NEGATIVE,
    "load": _INTEGER,
    "tw_start": _NUMBER,
    "tw_end": _NUMBER,
}


@dataclass(frozen=True, eq=False)
class DarpInstance:
    """One benchmark instance; node arrays are indexed by node id (length ``n_nodes``)."""

    name: str
    n_vehicles: int
    n_requests: int
    max_route_duration: float
    capacity: int
    max_ride_time: float
    coords: np.ndarray  # (n_nodes, 2)
    service_time: np.ndarray
    load: np.ndarray
    tw_start: np.ndarray
    tw_end: np.ndarray
    start_depot: int
    end_depot: int  # equals start_depot for the pr layout
    distance: np.ndarray  # (n_nodes, n_nodes) Euclidean, double precision; travel time = distance

    @property
    def n_nodes(self) -> int:
        return len(self.coords)

    def pickup(self, request: int) -> int:
        """Node id of the pickup of ``request`` (0-based request index)."""
        return request + 1

    def dropoff(self, request: int) -> int:
        """Node id of the drop-off of ``request`` (0-based request index)."""
        return request + 1 + self.n_requests

    def is_pickup(self, node: int) -> bool:
        return 1 <= node <= self.n_requests

    def is_dropoff(self, node: int) -> bool:
        return self.n_requests < node <= 2 * self.n_requests

    def request_of(self, node: int) -> int:
        """0-based request index of a pickup or drop-off node."""
        if self.is_pickup(node):
            return node - 1
        if self.is_dropoff(node):
            return node - 1 - self.n_requests
        raise ValueError(f"{self.name}: node {node} is not a pickup or drop-off")


def read_instance(path: str | Path) -> DarpInstance:
    """Parse a Cordeau 'a'/'b' or Cordeau-Laporte 'pr' file; raise ValueError on a malformed file."""
    path = Path(path)
    text = validation.read_text(path, "DARP instance")
    lines = [(number, line.split()) for number, line in enumerate(text.splitlines(), 1)]
    lines = [(number, fields) for number, fields in lines if fields]
    if not lines:
        raise ValueError(f"{path}: empty file")
    header_line, header = lines[0]
    vehicles, second, duration, capacity, ride = _parse_fields(path, header_line, header, _HEADER_FIELDS)
    node_lines = lines[1:]
    n_requests, has_end_depot = _layout(path, int(second), len(node_lines))
    validation.within_memory(  # the distance matrix and the coordinate differences it is computed from
        f"the distances between its {len(node_lines)} nodes",
        24 * len(node_lines) ** 2,
        {f"{path} requests": n_requests},
    )
    rows = np.array([_parse_fields(path, number, fields, _NODE_FIELDS) for number, fields in node_lines])
    for position, (number, _) in enumerate(node_lines):
        if rows[position, 0] != position:
            raise ValueError(f"{path}, line {number}: node id {rows[position, 0]:g}, expected {position}")
        if rows[position, 5] > rows[position, 6]:
            raise ValueError(
                f"{path}, line {number}: time window [{rows[position, 5]:g}, {rows[position, 6]:g}] "
                "closes before it opens"
            )
    _check_loads(path, rows, n_requests, [number for number, _ in node_lines])
    coords = rows[:, 1:3].copy()
    return DarpInstance(
        name=path.stem,
        n_vehicles=int(vehicles),
        n_requests=n_requests,
        max_route_duration=duration,
        capacity=int(capacity),
        max_ride_time=ride,
        coords=coords,
        service_time=rows[:, 3].copy(),
        load=rows[:, 4].astype(int),
        tw_start=rows[:, 5].copy(),
        tw_end=rows[:, 6].copy(),
        start_depot=0,
        end_depot=2 * n_requests + 1 if has_end_depot else 0,
        distance=np.linalg.norm(coords[:, None, :] - coords[None, :, :], axis=-1),
    )


def _layout(path: Path, second_field: int, n_node_lines: int) -> tuple[int, bool]:
    """Return (number of requests, has an end-depot line) from the header and the node-line count."""
    if n_node_lines == 2 * second_field + 2:
        return second_field, True
    if n_node_lines == second_field + 1 and second_field % 2 == 0:
        return second_field // 2, False
    raise ValueError(
        f"{path}: {n_node_lines} node lines, expected {2 * second_field + 2} (Cordeau layout, "
        f"{second_field} requests) or {second_field + 1} (pr layout, {second_field} nodes)"
    )


def _parse_fields(path: Path, number: int, fields: list[str], kinds: dict[str, str]) -> list[float]:
    if len(fields) != len(kinds):
        raise ValueError(f"{path}, line {number}: {len(fields)} fields, expected {len(kinds)} ({' '.join(kinds)})")
    return [
        _parse_value(path, number, name, kind, text) for (name, kind), text in zip(kinds.items(), fields, strict=True)
    ]


def _parse_value(path: Path, number: int, name: str, kind: str, text: str) -> float:
    """The number in ``text``, or a ValueError naming the file, the line, the field and what is wrong."""
    try:
        if "_" in text or not text.isascii():  # float() reads 1_0 as 10 and other scripts' digits
            raise ValueError(text)
        value = float(text)
    except ValueError:
        raise ValueError(f"{path}, line {number}: {name} {text!r} is not a number") from None
    if not math.isfinite(value):
        problem = "is not finite"
    elif kind in (_POSITIVE_INTEGER, _INTEGER) and not value.is_integer():
        problem = "is not an integer"
    elif (kind == _POSITIVE_INTEGER and value <= 0) or (kind == _NON_NEGATIVE and value < 0):
        problem = "is out of range"
    else:
        return value
    raise ValueError(f"{path}, line {number}: {name} {text!r} {problem} (expected a finite {kind})")


def _check_loads(path: Path, rows: np.ndarray, n_requests: int, line_numbers: list[int]) -> None:
    """Each pickup carries +q > 0 and its drop-off -q; the depots carry nothing."""
    for request in range(n_requests):
        pickup, dropoff = request + 1, request + 1 + n_requests
        q_pick, q_drop = rows[pickup, 4], rows[dropoff, 4]
        if q_pick <= 0 or q_drop != -q_pick:
            raise ValueError(
                f"{path}, line {line_numbers[dropoff]}: load mismatch for request {request + 1}: "
                f"pickup {q_pick:g}, drop-off {q_drop:g} (expected +q at the pickup and -q at the drop-off)"
            )
    depots = [0] + ([2 * n_requests + 1] if len(rows) == 2 * n_requests + 2 else [])
    for depot in depots:
        if rows[depot, 4] != 0:
            raise ValueError(f"{path}, line {line_numbers[depot]}: depot load {rows[depot, 4]:g}, expected 0")
