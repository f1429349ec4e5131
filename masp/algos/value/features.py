"""The post-decision state of one vehicle as a row of numbers: what a learned value reads.

A decision leaves each vehicle a route. What the rest of the episode costs depends on where and when that route
ends (the vehicle is then free for the requests still to come), how full it is now, and how much of the demand is
still to come after it is free. Every feature is read from the world and the public demand model (the config's
Poisson rate and horizon, or the paper's schedule; origins uniform over the grid), never from the episode's future.
Each is scaled to about [-1, 1] on the fleet tasks, so that one small network fits them all.
"""

from __future__ import annotations

import numpy as np

from masp.algos.planners.heuristics import PICKUP, Stop
from masp.algos.planners.insertion import route_cost
from masp.envs.shuttle.config import ShuttleConfig
from masp.envs.shuttle.demand import paper_request_times
from masp.envs.shuttle.types import WAITING, Cell, EpisodeState, Shuttle
from masp.networks.travel import Travel

FEATURES = (
    "free_in",  # steps until the route's last stop, / TIME_SCALE
    "end_x",  # where the route ends, -0.5 .. 0.5 across the grid
    "end_y",
    "end_remoteness",  # mean steps from the end to a uniform origin, / the grid's width + height
    "stops",  # stops left on the route, / capacity
    "pickups",  # pickups among them, / capacity
    "onboard",  # passengers aboard now, / capacity
    "demand_left",  # expected requests still to come after now, / the episode's expected total
    "demand_after_free",  # expected requests still to come after the route ends, / the same
    "clock",  # t / max_cycles
    "nearest_other",  # steps from the route's end to the nearest other vehicle's place, / width + height
    "mean_other",  # mean steps from the route's end to the other vehicles' places, / width + height
    # the fleet's load now (the same for every plan of a decision): lets the value put a busy period's cost on
    # the load rather than on the vehicle that happens to be busy longest
    "open_requests",  # passengers waiting or aboard, / (vehicles x capacity)
)
TIME_SCALE = 20.0  # steps: a long route on the 10x10 grid; keeps free_in about in [0, 2]


def route_end(shuttle: Shuttle, t: int, stops: list[Stop], travel: Travel) -> tuple[Cell, int]:
    """Where ``stops`` end and when, driven from the shuttle's place (reached ``steps_left`` from ``t``); a
    pickup of a request not made yet waits for it, as ``route_cost`` times it."""
    start = t + shuttle.steps_left
    if not stops:
        return shuttle.cell, start
    times: list[int] = []  # the dispatcher's own plan: no seat bound to check (len(stops) is never passed)
    route_cost(shuttle.cell, start, stops, 0, len(stops), travel=travel, times=times)
    return stops[-1].cell, times[-1]


class FeatureMaker:
    """Post-decision features of one task's vehicles; what depends on the config alone is made once."""

    def __init__(self, config: ShuttleConfig) -> None:
        self.config = config
        width, height = config.width, config.height
        self.span = float(width + height)
        # mean |x - X| over a uniform X on 0..width-1, for every x (and the same for y)
        xs, ys = np.arange(width), np.arange(height)
        self.remote_x = np.abs(xs[:, None] - xs[None, :]).mean(axis=1)
        self.remote_y = np.abs(ys[:, None] - ys[None, :]).mean(axis=1)
        if config.demand == "paper":
            self.schedule = np.array(
                paper_request_times(config.initial_requests, config.request_interval, config.total_requests)
            )
            self.total = float(max(len(self.schedule), 1))
        else:
            self.schedule = None
            self.total = max(config.initial_requests + config.poisson_rate * config.poisson_horizon, 1.0)

    def demand_after(self, t: int) -> float:
        """Expected requests made after step ``t``, / the episode's expected total."""
        if self.schedule is not None:
            return float((self.schedule > t).sum()) / self.total
        return self.config.poisson_rate * max(0, self.config.poisson_horizon - t) / self.total

    def rows(self, world: EpisodeState, vehicles: list[Shuttle], routes: list[list[Stop]]) -> np.ndarray:
        """One row of ``FEATURES`` per (vehicle, its route) pair, for the world at its time ``t``."""
        config, t = self.config, world.t
        capacity = float(config.capacity)
        places = [s.cell for s in world.shuttles]
        demand_left = self.demand_after(t)
        waiting = sum(p.status == WAITING for p in world.waiting)
        open_requests = (waiting + sum(len(s.onboard) for s in world.shuttles)) / (capacity * len(world.shuttles))
        out = np.empty((len(vehicles), len(FEATURES)), dtype=np.float32)
        for row, (shuttle, route) in enumerate(zip(vehicles, routes)):
            (x, y), end = route_end(shuttle, t, route, world.travel)
            others = [abs(x - px) + abs(y - py) for i, (px, py) in enumerate(places) if i != shuttle.index]
            out[row] = (
                (end - t) / TIME_SCALE,
                x / max(config.width - 1, 1) - 0.5,
                y / max(config.height - 1, 1) - 0.5,
                (self.remote_x[x] + self.remote_y[y]) / self.span,
                len(route) / capacity,
                sum(stop.kind == PICKUP for stop in route) / capacity,
                len(shuttle.onboard) / capacity,
                demand_left,
                self.demand_after(end),
                t / config.max_cycles,
                min(others, default=0) / self.span,
                sum(others) / max(len(others), 1) / self.span,
                open_requests,
            )
        return out
