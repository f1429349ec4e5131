"""Demand generators. Each returns the whole episode's requests at reset, sorted by request time.

Drawing everything at reset gives the same requests as the published env, which draws a passenger
when it appears: passenger sampling is its only use of the generator, so the order of draws is the
same. The demand is then a fixed function of the seed, independent of the actions taken.

A Poisson draw keeps at most ``MAX_REQUESTS`` requests (the earliest); the config's bound on the
expected count keeps draws far below that, so the cut only guarantees that reset() ends.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np

from masp.core.validation import is_int

from .config import MAX_REQUESTS, ShuttleConfig
from .types import Cell, Passenger


def generate_demand(config: ShuttleConfig, rng: np.random.Generator) -> list[Passenger]:
    if config.demand == "paper":
        times = paper_request_times(config.initial_requests, config.request_interval, config.total_requests)
    elif config.demand == "poisson":
        per_step = rng.poisson(config.poisson_rate, size=config.poisson_horizon)
        times = [0] * config.initial_requests + np.repeat(np.arange(1, config.poisson_horizon + 1), per_step).tolist()[
            : MAX_REQUESTS - config.initial_requests
        ]
    else:
        return parse_scenario(config.scenario, config)
    passengers = []
    for index, t in enumerate(times):
        origin, destination = _draw_trip(rng, config.grid_size)
        passengers.append(Passenger(index, origin, destination, int(t), config.max_wait, config.max_ride))
    return passengers


def sample_future(config: ShuttleConfig, t: int, released: int, horizon: int, draw: int) -> list[Passenger]:
    """Requests the demand model could still make in steps ``t + 1 .. t + horizon``, given that
    ``released`` requests were made up to ``t``: a sample from the env's own demand distribution, for
    planners that look ahead. It never reads an episode's actual future (an explicit scenario is the
    exception: it is known in advance by definition).

    ``draw`` numbers the sample. Each future step's requests come from a generator seeded by
    ``(draw, step)``, so a planner that asks again at a later step sees the same future for the steps
    still ahead: its plans do not flip between steps on sampling noise alone.
    """
    if config.demand == "scenario":
        return [p for p in parse_scenario(config.scenario, config) if t < p.request_time <= t + horizon]
    if config.demand == "paper":
        schedule = paper_request_times(config.initial_requests, config.request_interval, config.total_requests)
        counts = Counter(schedule[released:])
    passengers: list[Passenger] = []
    for step in range(t + 1, t + horizon + 1):
        rng = np.random.default_rng((draw, step))
        if config.demand == "paper":
            count = counts[step]
        else:
            count = int(rng.poisson(config.poisson_rate)) if step <= config.poisson_horizon else 0
        for _ in range(count):
            origin, destination = _draw_trip(rng, config.grid_size)
            index = released + len(passengers)
            passengers.append(Passenger(index, origin, destination, step, config.max_wait, config.max_ride))
    return passengers


def paper_request_times(initial: int, interval: int, total: int) -> list[int]:
    """``initial`` requests at t = 0, then one at every multiple of ``interval`` until ``total``."""
    return [0] * initial + [interval * k for k in range(1, total - initial + 1)]


def _draw_trip(rng: np.random.Generator, grid: Cell) -> tuple[Cell, Cell]:
    # One size-2 draw for the origin, then size-2 draws until the destination differs, as published.
    high = np.asarray(grid)
    ox, oy = rng.integers(0, high)
    while True:
        dx, dy = rng.integers(0, high)
        if (dx, dy) != (ox, oy):
            return (int(ox), int(oy)), (int(dx), int(dy))


def parse_scenario(requests: Sequence[dict] | None, config: ShuttleConfig) -> list[Passenger]:
    """Validate an explicit scenario; a bad entry raises ValueError naming the request and field.

    A request must be made before ``max_cycles``: a later one could never board, and an episode
    that silently never made it would look fully served.
    """
    passengers = []
    for i, req in enumerate(requests or ()):
        where = f"scenario request {i}"
        if not isinstance(req, dict):
            raise ValueError(f"{where} must be an object with origin, destination, request_time")
        missing = {"origin", "destination", "request_time"} - set(req)
        if missing:
            raise ValueError(f"{where} lacks {', '.join(sorted(missing))}")
        unknown = set(req) - {"origin", "destination", "request_time", "max_wait", "max_ride"}
        if unknown:
            raise ValueError(f"{where} has unknown field(s) {', '.join(sorted(unknown))}")
        origin = _cell(req["origin"], config, f"{where} origin")
        destination = _cell(req["destination"], config, f"{where} destination")
        if origin == destination:
            raise ValueError(f"{where} has origin == destination {origin}")
        t = req["request_time"]
        if not is_int(t) or t < 0:
            raise ValueError(f"{where} request_time must be an integer >= 0, got {t!r}")
        t = int(t)  # numpy integers are taken, and kept as Python ones
        if t >= config.max_cycles:
            raise ValueError(
                f"{where} request_time {t} must be < max_cycles={config.max_cycles} "
                "(the episode ends before it could be served)"
            )
        limits = {}
        for key, default in (("max_wait", config.max_wait), ("max_ride", config.max_ride)):
            value = req.get(key, default)
            if value is not None and (not is_int(value) or value < 1):
                raise ValueError(f"{where} {key} must be an integer >= 1, got {value!r}")
            limits[key] = None if value is None else int(value)
        passengers.append(Passenger(i, origin, destination, t, **limits))
    order = sorted(passengers, key=lambda p: p.request_time)
    for index, p in enumerate(order):
        p.index = index
    return order


def _cell(value: object, config: ShuttleConfig, what: str) -> Cell:
    ok = isinstance(value, list | tuple | np.ndarray) and len(value) == 2 and all(is_int(v) for v in value)
    if not ok:
        raise ValueError(f"{what} must be a pair of integers, got {value!r}")
    x, y = int(value[0]), int(value[1])
    if not (0 <= x < config.width and 0 <= y < config.height):
        raise ValueError(f"{what} {(x, y)} is outside the {config.width}x{config.height} grid")
    return (x, y)
