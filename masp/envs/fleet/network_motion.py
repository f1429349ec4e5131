"""Where one step toward a stop takes a vehicle on a road network: positions as a node or a point along an edge.

A position ``p < V`` is "at node ``p``"; the positions from ``V`` on are the points inside the edges, in the
network's edge order: an edge of travel time ``tau`` has ``tau - 1`` of them, the first one step after its
source. Per position the tables hold the node it is at (-1 inside an edge), the node it reaches at the end of
its edge (itself at a node), the steps left until then (0 at a node), the position one step on (inside an
edge) and its coordinates (interpolated along the edge; also in float32, per axis, in the bounding box, for
the observations). They are made once per network (cached by the network's identity, their memory checked
first) and shared by every copy.

The rule of a step, for every vehicle at once: at node ``u`` with target ``v != u`` a vehicle enters the
edge ``u -> next_hops[u, v]`` (arriving at its end at once when it takes one step); inside an edge it goes on
whatever its target (no turning back on an edge); at its target it stays. The edge of ``(u, hop)`` is found by
a binary search of the sorted edge keys ``u * V + hop``, not a V x V table. ``eta(position, target)`` is the
steps left plus ``travel_times[node reached, target]``: the steps the rule takes to get there.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field

import numpy as np

from masp.core import validation
from masp.networks import RoadNetwork

# Per position: node_at, reaches, steps_left, ahead (int64 each), coordinates (2 float64), scaled and placed
# (2 float32 each), and the int64 intermediates that build them; per edge: its key, its entry position and its
# first inner position.
_BYTES_PER_POSITION = 8 * 4 + 16 + 16 + 32
_BYTES_PER_EDGE = 8 * 3
# The nearest nodes the observation's one-copy listings read first (NetworkMotion.nearest_nodes): enough to
# hold the nearest few vehicles or requests when each node has about one of them or fewer.
NEAREST_NODES = 256


@dataclass(frozen=True)
class NetworkMotion:
    """The position tables of one network (read-only int64 arrays over positions, unless said)."""

    num_nodes: int
    node_at: np.ndarray  # [P] the node a position is at, -1 inside an edge
    reaches: np.ndarray  # [P] the node at the end of its edge (itself at a node)
    steps_left: np.ndarray  # [P] steps until then (0 at a node)
    ahead: np.ndarray  # [P] the position one step on along its edge (itself at a node)
    coordinates: np.ndarray  # [P, 2] float64, interpolated along the edge
    edge_keys: np.ndarray  # [E] source * V + target, sorted (the network's edge order)
    entry: np.ndarray  # [E] the position one step into each edge (its target when it takes one step)
    travel: np.ndarray  # [V * V] the network's travel times, raveled: a uint16 copy where they fit (a gather
    # of many random pairs, as the listings and the other vehicles' ETAs make, runs 3x faster on a table a
    # quarter the size of int64), else a view of the network's
    next_hops: np.ndarray  # [V * V] the network's next hops, raveled (a view)
    time_scale: int  # the longest shortest travel time (at least 1): what the observations divide times by
    longest_eta: int  # the longest ETA from any position: the longest steps left plus the longest travel time
    scaled: np.ndarray  # [2, P] float32 x and y of each position in the box, in [0, 1]: offsets are differences
    placed: np.ndarray  # [2, P] float32 x and y mapped to [-1, 1]
    _nearest: dict = field(default_factory=dict, compare=False, repr=False)  # nearest_nodes' tables, by count

    @property
    def num_positions(self) -> int:
        return len(self.node_at)

    def eta(self, position: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Steps from ``position`` to the node ``target`` (arrays that broadcast) under the rule of a step."""
        v = self.num_nodes
        return self.steps_left.take(position) + self.travel.take(self.reaches.take(position) * v + target)

    def nearest_nodes(self, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ``count`` nodes nearest each node (``min(count, V)``), by travel time from it, ties to the lower
        node: [V, count] the nodes (int32) and their travel times (int32), and [V] the travel time to the next
        nearest beyond them (int32 max where they are all the nodes). Made on first use, row blocks at a time."""
        if count not in self._nearest:
            v = self.num_nodes
            kept = min(count, v)
            nodes, times = np.empty((v, kept), np.int32), np.empty((v, kept), np.int32)
            beyond = np.full(v, np.iinfo(np.int32).max, np.int32)
            for start in range(0, v, 256):  # 256 rows of int64 keys at a time
                rows = self.travel[start * v : min(start + 256, v) * v].reshape(-1, v)
                keys = rows.astype(np.int64) * v + np.arange(v)
                if kept < v:
                    keys = np.partition(keys, kept, axis=-1)
                    beyond[start : start + len(rows)] = keys[:, kept] // v
                keys = np.sort(keys[:, :kept], axis=-1)
                nodes[start : start + len(rows)], times[start : start + len(rows)] = keys % v, keys // v
            self._nearest[count] = (nodes, times, beyond)
        return self._nearest[count]

    def step(self, position: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The positions one step on toward the nodes ``target`` (same shape): the rule in the docstring."""
        node = self.node_at.take(position)
        leaving = np.flatnonzero((node >= 0) & (node != target))
        after = self.ahead.take(position)  # inside an edge: on; at a node: stays
        if len(leaving):
            v = self.num_nodes
            u = node.ravel()[leaving]
            hop = self.next_hops.take(u * v + target.ravel()[leaving])
            edge = np.searchsorted(self.edge_keys, u * v + hop)
            after.ravel()[leaving] = self.entry.take(edge)
        return after


_CACHE: weakref.WeakKeyDictionary[RoadNetwork, NetworkMotion] = weakref.WeakKeyDictionary()


def position_count(network: RoadNetwork) -> int:
    """The positions of ``network``: its nodes and every edge's ``tau - 1`` inner points."""
    return network.num_nodes + int(network.times.astype(np.int64).sum()) - network.num_edges


def network_motion(network: RoadNetwork) -> NetworkMotion:
    """The position tables of ``network`` (cached: one per network object, dropped with it)."""
    if not isinstance(network, RoadNetwork):
        validation.fail("network", "a masp.networks.RoadNetwork", type(network).__name__)
    if network not in _CACHE:
        nbytes = _BYTES_PER_POSITION * position_count(network) + _BYTES_PER_EDGE * network.num_edges
        nbytes += 2 * network.num_nodes**2  # the compact travel times
        nbytes += 8 * network.num_nodes * min(network.num_nodes, NEAREST_NODES)  # nearest_nodes' tables, if made
        causes = {"network.num_nodes": network.num_nodes, "network.num_edges": network.num_edges}
        validation.within_memory("the network's position tables", nbytes, causes)
        _CACHE[network] = _tables(network)
    return _CACHE[network]


def _tables(network: RoadNetwork) -> NetworkMotion:
    v = network.num_nodes
    sources, targets = network.sources.astype(np.int64), network.targets.astype(np.int64)
    times = network.times.astype(np.int64)
    inner = times - 1
    first_inner = v + np.cumsum(inner) - inner  # [E] the first inner position of each edge
    edge = np.repeat(np.arange(network.num_edges), inner)  # [P - V] the edge of each inner position
    along = np.arange(len(edge)) - (first_inner - v)[edge] + 1  # steps from the edge's source: 1 .. tau - 1
    nodes = np.arange(v)
    node_at = np.concatenate([nodes, np.full(len(edge), -1)])
    reaches = np.concatenate([nodes, targets[edge]])
    steps_left = np.concatenate([np.zeros(v, np.int64), times[edge] - along])
    inner_ahead = np.where(along < times[edge] - 1, v + np.arange(len(edge)) + 1, targets[edge])
    ahead = np.concatenate([nodes, inner_ahead])
    fraction = (along / times[edge])[:, None]
    start, end = network.coordinates[sources[edge]], network.coordinates[targets[edge]]
    low, high = network.coordinates.min(0), network.coordinates.max(0)
    inner_xy = np.clip(start + fraction * (end - start), low, high)  # inside the box, rounding aside
    coordinates = np.concatenate([network.coordinates, inner_xy])
    entry = np.where(times == 1, targets, first_inner)
    tables = [node_at, reaches, steps_left, ahead, coordinates, sources * v + targets, entry]
    for table in tables:
        table.flags.writeable = False  # shared by every copy and every env on the network
    # (no reference to the network itself: the cache's values must not keep its keys alive)
    span = np.where(high > low, high - low, 1.0)  # the bounding box's sides (1 where the nodes share a coordinate)
    longest_trip = int(network.travel_times.max())
    travel = network.travel_times.ravel()
    if longest_trip < 2**16:
        travel = travel.astype(np.uint16)
        travel.flags.writeable = False
    longest_eta = int(steps_left.max(initial=0)) + longest_trip
    scale = max(1, longest_trip)
    box = (coordinates - low) / span  # in [0, 1] exactly (rounding is monotone), so differences stay in [-1, 1]
    scaled, placed = np.ascontiguousarray(box.T, np.float32), np.ascontiguousarray((2 * box - 1).T, np.float32)
    scaled.flags.writeable = placed.flags.writeable = False
    return NetworkMotion(v, *tables, travel, network.next_hops.ravel(), scale, longest_eta, scaled, placed)
