"""``random_network(nodes, seed)``: a strongly connected random road network, for tests and benchmarks.

A one-way ring through every node in a random order makes it strongly connected whatever else is drawn;
random chords between other pairs add shortcuts (and so choices of way). Coordinates are uniform in the unit
square, travel times uniform integers in [1, ``longest``] (not tied to the coordinates: the core reads the
times, and the coordinates only for what it shows)."""

from __future__ import annotations

import numpy as np

from masp.core.validation import integer

from .network import EDGE_TIME, EDGES, NODES, RoadNetwork


def random_network(nodes: int, seed: int, *, chords: int | None = None, longest: int = 5) -> RoadNetwork:
    """A random ring of ``nodes`` nodes plus ``chords`` random chords (default ``2 * nodes``; fewer where
    the nodes have fewer free pairs: a pair drawn twice or already on the ring is kept once), each edge
    taking 1 to ``longest`` steps; the same arguments give the same network."""
    integer("nodes", nodes, 2, NODES)
    integer("seed", seed, 0)
    integer("chords", chords, 0, EDGES, optional=True)
    integer("longest", longest, 1, EDGE_TIME)
    chords = 2 * nodes if chords is None else chords
    if nodes + chords > EDGES.value:
        raise ValueError(f"nodes + chords must be at most {EDGES.value} (masp's limit on {EDGES.counts})")
    rng = np.random.default_rng(seed)
    order = rng.permutation(nodes)
    sources = np.concatenate([order, rng.integers(0, nodes, chords)])
    targets = np.concatenate([np.roll(order, -1), rng.integers(0, nodes, chords)])
    keep = sources != targets
    keys = sources[keep].astype(np.int64) * nodes + targets[keep]
    _, first = np.unique(keys, return_index=True)  # one edge per ordered pair, the ring's before any chord
    sources, targets = sources[keep][first], targets[keep][first]
    times = rng.integers(1, longest + 1, len(sources))
    return RoadNetwork(rng.random((nodes, 2)), sources, targets, times)
