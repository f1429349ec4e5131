"""One copy's requests drawn in bulk, exactly as ``masp/envs/shuttle/demand.py`` draws them one at a time.

The per-object env draws each trip's origin as one size-2 ``integers`` call, then destinations until one
differs. numpy's generator gives the same numbers whether pairs are drawn one call at a time or many in one
call, so the pairs are drawn in blocks of exactly as many as the trips still need (never one more: a reset
without a seed draws on from the same generator, as the per-object env's does) and a destination equal to its
origin only shifts the pairs after it.
"""

from __future__ import annotations

import numpy as np

from masp.demand import NodeDemand

from ..shuttle.config import MAX_REQUESTS, ShuttleConfig
from ..shuttle.demand import paper_request_times


def request_times(config: ShuttleConfig, rng: np.random.Generator) -> np.ndarray:
    """The request times of one episode, sorted; Poisson counts come first from ``rng``, as today's."""
    if config.demand == "paper":
        return np.array(
            paper_request_times(config.initial_requests, config.request_interval, config.total_requests), np.int64
        )
    per_step = rng.poisson(config.poisson_rate, size=config.poisson_horizon)
    later = np.repeat(np.arange(1, config.poisson_horizon + 1), per_step)[: MAX_REQUESTS - config.initial_requests]
    return np.concatenate([np.zeros(config.initial_requests, np.int64), later])


def node_demand_trips(
    demand: NodeDemand, config: ShuttleConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One copy's requests from ``demand`` over the config's ``poisson_horizon`` steps, made from step 1 on as
    the Poisson demand's are (a draw past ``MAX_REQUESTS`` is cut, as a Poisson draw is)."""
    times, origins, destinations = (a[:MAX_REQUESTS] for a in demand.draw(rng, config.poisson_horizon))
    return times + 1, origins, destinations


def draw_trips(rng: np.random.Generator, count: int, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` (origin, destination) cells (``x + width * y``) with origin != destination."""
    high = np.array((width, height))
    origins, destinations = np.empty(count, np.int64), np.empty(count, np.int64)
    done, pending = 0, np.empty(0, np.int64)  # pending: pairs drawn, not yet used
    while done < count:
        need = 2 * (count - done) - len(pending)
        if need > 0:
            pairs = rng.integers(0, high, size=(need, 2))
            pending = np.concatenate([pending, pairs[:, 0] + width * pairs[:, 1]])
        origin, destination = pending[0::2], pending[1::2]
        clash = np.flatnonzero(origin[: len(destination)] == destination)
        good = clash[0] if len(clash) else len(destination)
        origins[done : done + good], destinations[done : done + good] = origin[:good], destination[:good]
        done += good
        if not len(clash):
            break
        # Trip ``done`` drew its own origin as destination: its origin stays, the search goes on after it.
        pending = np.concatenate([pending[2 * good : 2 * good + 1], pending[2 * good + 2 :]])
    return origins, destinations
