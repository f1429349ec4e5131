"""Requests drawn over a road network where no trips are at hand: origins and destinations weighted by what stands
at each node (buildings, population), request counts following a time-of-day profile.

``node_weights(network, points, weights)`` snaps weighted points (building centroids, say, and their floor areas) to
the nearest nodes and sums them per node; ``NodeDemand(weights, profile)`` draws one episode's requests from a
generator: in each step a Poisson count at ``rate * profile[hour of the step]``, each request's origin and destination
two different nodes drawn in proportion to the weights. The same generator state gives the same requests.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from masp.core import validation
from masp.core.validation import Limit
from masp.networks import RoadNetwork

HOURS = 24
REQUESTS = Limit(10_000_000, "requests of one drawn episode")
STEPS = Limit(10_000_000, "steps of one drawn episode")
# A weekday's shape, relative to its mean (morning and evening peaks, a quiet night); each hour one value.
WEEKDAY = (
    0.25, 0.15, 0.1, 0.1, 0.2, 0.5, 1.2, 1.9, 1.8, 1.2, 1.0, 1.0,
    1.1, 1.0, 1.0, 1.2, 1.6, 1.9, 1.6, 1.2, 0.9, 0.7, 0.5, 0.35,
)  # fmt: skip
FLAT = (1.0,) * HOURS


def node_weights(network: RoadNetwork, points, weights=None) -> np.ndarray:
    """[V] the sum of ``weights`` (default 1 each) of the ``points`` [P, 2] nearest each node (scipy's KD-tree over
    the network's coordinates), so that a node draws requests in proportion to what stands near it."""
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or not np.isfinite(points).all():
        validation.fail("points", "an array [P, 2] of finite (x, y)", f"shape {points.shape}")
    weights = np.ones(len(points)) if weights is None else np.asarray(weights, dtype=float)
    if weights.shape != (len(points),) or not np.isfinite(weights).all() or (weights < 0).any():
        validation.fail("weights", f"{len(points)} finite numbers >= 0, one per point", f"shape {weights.shape}")
    nearest = cKDTree(network.coordinates).query(points)[1] if len(points) else np.zeros(0, int)
    return np.bincount(nearest, weights=weights, minlength=network.num_nodes)


@dataclass(frozen=True)
class NodeDemand:
    """Requests at ``rate`` per step on average over the day, shaped by ``profile`` (one factor per hour, scaled
    to a mean of 1), between nodes drawn in proportion to ``weights`` [V] (at least two nodes with weight)."""

    weights: np.ndarray
    rate: float
    step_seconds: float = 30.0
    profile: tuple[float, ...] = WEEKDAY
    start_hour: float = 0.0  # the hour of the day at step 0
    _p: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        weights = np.asarray(self.weights, dtype=float)
        if weights.ndim != 1 or not np.isfinite(weights).all() or (weights < 0).any() or (weights > 0).sum() < 2:
            validation.fail("weights", "finite numbers >= 0 per node, at least two of them above 0", "another array")
        validation.number("rate", self.rate, 0, open_low=True)
        validation.number("step_seconds", self.step_seconds, 0, open_low=True)
        validation.number("start_hour", self.start_hour, 0, HOURS, open_high=True)
        profile = np.asarray(self.profile, dtype=float)
        if profile.shape != (HOURS,) or not np.isfinite(profile).all() or (profile < 0).any() or profile.sum() == 0:
            validation.fail("profile", f"{HOURS} finite factors >= 0, one per hour, not all 0", f"{len(profile)}")
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "profile", tuple(profile / profile.mean()))
        object.__setattr__(self, "_p", weights / weights.sum())

    def rates(self, steps: int) -> np.ndarray:
        """[steps] the expected requests made in each step."""
        hour = (self.start_hour + np.arange(steps) * self.step_seconds / 3600) % HOURS
        return self.rate * np.asarray(self.profile)[hour.astype(int)]

    def draw(self, rng: np.random.Generator, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One episode of ``steps`` steps: (request steps, origins, destinations) [R], by request step."""
        validation.integer("steps", steps, 1, STEPS)
        rates = self.rates(steps)
        expected = float(rates.sum())
        if expected > REQUESTS.value / 2:  # a Poisson draw stays well within twice its mean
            raise ValueError(
                f"rate x steps expects {expected:.0f} requests, over masp's limit of {REQUESTS.value // 2}"
            )
        counts = rng.poisson(rates)
        times = np.repeat(np.arange(steps), counts)
        origins = rng.choice(len(self._p), size=len(times), p=self._p)
        destinations = rng.choice(len(self._p), size=len(times), p=self._p)
        clash = np.flatnonzero(origins == destinations)
        while len(clash):  # a trip goes somewhere else: redraw the destinations that equal their origin
            destinations[clash] = rng.choice(len(self._p), size=len(clash), p=self._p)
            clash = clash[origins[clash] == destinations[clash]]
        return times, origins, destinations
