"""``RoadNetwork``: nodes with coordinates, directed edges with integer travel times in steps, refused in one
line when it is not a network a fleet can drive (docs/networks.md).

A network is checked whole when it is built: sizes within ``NODES`` and ``EDGES``, every edge between two
different existing nodes, one edge per ordered pair, every travel time an integer number of steps in
[1, ``EDGE_TIME``], and every node able to reach every other. Its all-pairs tables are made on first use,
once, after their memory is checked (``paths``)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from masp.core.validation import Limit, fail, is_int, plain, within_memory

from .paths import all_pairs, table_bytes

NODES = Limit(1_000_000, "nodes of one road network")
EDGES = Limit(10_000_000, "edges of one road network")
EDGE_TIME = Limit(1_000_000, "steps one edge takes")
SHOWN_COMPONENTS = 5  # component sizes an unreachable network's error lists


class RoadNetwork:
    """A strongly connected directed network whose edges take whole numbers of steps.

    :param coordinates: [V, 2] finite (x, y) per node; node ``i`` is row ``i``.
    :param sources, targets: [E] node ids: edge ``e`` goes from ``sources[e]`` to ``targets[e]``.
    :param times: [E] integer travel times in steps, each in [1, ``EDGE_TIME``].
    :param names: optional distinct non-empty strings, one per node (``node_named`` looks them up).

    The stored edges are sorted by source, then target (``sources``, ``targets``, ``times``: read-only int32).
    ``travel_times[u, v]`` is the shortest time from ``u`` to ``v``; ``next_hops[u, v]`` the node after ``u``
    on a shortest way there: ``v`` when the edge ``u -> v`` is one, else the lowest-numbered such node (``u``
    when ``u == v``). Both are computed on first use and cached."""

    def __init__(
        self,
        coordinates: Any,
        sources: Any,
        targets: Any,
        times: Any,
        *,
        names: Sequence[str] | None = None,
    ) -> None:
        coordinates = _coordinates(coordinates)
        num_nodes = len(coordinates)
        self._names = _names(names, num_nodes)
        sources = _node_ids("source", sources, num_nodes)
        targets = _node_ids("target", targets, num_nodes)
        if len(sources) != len(targets):
            raise ValueError(f"sources and targets must have one entry per edge, got {len(sources)} and {len(targets)}")
        loops = np.flatnonzero(sources == targets)
        if len(loops):
            edge = int(loops[0])
            raise ValueError(f"edge {edge} goes from node {sources[edge]} to itself: an edge joins two different nodes")
        times = _times(times, sources, targets)
        order = np.lexsort((targets, sources))
        sources, targets, times = sources[order], targets[order], times[order]
        _refuse_duplicates(sources, targets, order)
        _refuse_unreachable(num_nodes, sources, targets)
        self._coordinates = _frozen(coordinates)
        self._sources, self._targets, self._times = _frozen(sources), _frozen(targets), _frozen(times)
        self._tables: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def from_edges(
        cls, coordinates: Any, edges: Iterable[tuple[int, int, int]], *, names: Sequence[str] | None = None
    ) -> RoadNetwork:
        """A network from ``(source, target, travel time)`` triples."""
        triples = []
        for index, edge in enumerate(edges):
            if not (isinstance(edge, Sequence | np.ndarray) and len(edge) == 3):
                fail(f"edge {index}", "a (source, target, travel time) triple", plain(edge))
            triples.append(tuple(plain(item) for item in edge))
            if len(triples) > EDGES.value:
                raise ValueError(f"edges must hold at most {EDGES.value} triples (masp's limit on {EDGES.counts})")
        sources, targets, times = zip(*triples, strict=True) if triples else ((), (), ())
        return cls(coordinates, list(sources), list(targets), list(times), names=names)

    @property
    def num_nodes(self) -> int:
        return len(self._coordinates)

    @property
    def num_edges(self) -> int:
        return len(self._sources)

    @property
    def coordinates(self) -> np.ndarray:
        """[V, 2] float64 (x, y) of each node, read-only."""
        return self._coordinates

    @property
    def sources(self) -> np.ndarray:
        return self._sources

    @property
    def targets(self) -> np.ndarray:
        return self._targets

    @property
    def times(self) -> np.ndarray:
        return self._times

    @property
    def names(self) -> tuple[str, ...] | None:
        return self._names

    @property
    def travel_times(self) -> np.ndarray:
        """[V, V] shortest travel times in steps, read-only: int32, or int64 where a time could pass 2**31."""
        return self._all_pairs()[0]

    @property
    def next_hops(self) -> np.ndarray:
        """[V, V] int32, read-only: the node after ``u`` on a shortest way from ``u`` to ``v``."""
        return self._all_pairs()[1]

    def _all_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        if self._tables is None:
            longest = int(self._times.max(initial=0))
            within_memory(
                "the network's all-pairs travel times and next hops", table_bytes(self.num_nodes, longest),
                {"nodes": self.num_nodes},
            )  # fmt: skip
            travel, hops = all_pairs(self.num_nodes, self._sources, self._targets, self._times)
            self._tables = (_frozen(travel), _frozen(hops))
        return self._tables

    def edge_time(self, source: Any, target: Any) -> Any:
        """The travel time of the edge ``source -> target`` (node ids, or arrays of them: an array back);
        a ValueError naming the first pair that no edge joins."""
        source, target = np.broadcast_arrays(self.check_nodes(source, "source"), self.check_nodes(target, "target"))
        wanted = source.astype(np.int64) * self.num_nodes + target
        known = self._sources.astype(np.int64) * self.num_nodes + self._targets
        found = np.minimum(np.searchsorted(known, wanted), max(self.num_edges - 1, 0))
        missing = np.flatnonzero(known[found] != wanted) if self.num_edges else np.arange(wanted.size)
        if len(missing):
            first = np.unravel_index(missing[0], wanted.shape)
            raise ValueError(f"no edge goes from node {source[first]} to node {target[first]}")
        times = self._times[found]
        return int(times) if times.ndim == 0 else times

    def path(self, source: int, target: int) -> list[int]:
        """The nodes of the shortest way from ``source`` to ``target`` that the next hops follow, both ends in."""
        node, target = self.check_node(source, "source"), self.check_node(target, "target")
        way = [node]
        while node != target:
            node = int(self.next_hops[node, target])
            way.append(node)
        return way

    def check_node(self, node: Any, what: str) -> int:
        """``node`` as a Python int when it is a node of the network; else a ValueError naming ``what``
        (``"request 3's origin"``)."""
        if not (is_int(node) and 0 <= node < self.num_nodes):
            fail(what, _node_range(self.num_nodes), plain(node))
        return int(node)

    def check_nodes(self, nodes: Any, what: str) -> np.ndarray:
        """``nodes`` (any shape) as an int32 array when each is a node of the network; else a ValueError
        naming ``what`` and the first bad entry's index (``request origins[3]``)."""
        array = np.asarray(nodes)
        flat = array.reshape(-1)
        bad = _first_outside(flat, 0, self.num_nodes - 1)
        if bad is not None:
            index = ", ".join(map(str, np.unravel_index(bad, array.shape)))
            fail(f"{what}[{index}]" if array.ndim else what, _node_range(self.num_nodes), _entry(flat, bad))
        return array.astype(np.int32)

    def node_named(self, name: str) -> int:
        if self._names is None:
            raise ValueError(f"this network's nodes have no names, so none is called {name!r}")
        if name not in self._names:
            raise ValueError(f"no node of this network is called {name!r}")
        return self._names.index(name)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.num_nodes} nodes, {self.num_edges} edges)"


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False  # the tables are shared by every user of the network: nobody may edit them
    return array


def _node_range(num_nodes: int) -> str:
    return f"a node id in [0, {num_nodes - 1}] (the network has {num_nodes} nodes)"


def _array(where: str, values: Any, what: str) -> np.ndarray:
    try:
        # a bool among ints would become 1: kept as objects, so that the entry check refuses it
        mixed = isinstance(values, list | tuple) and any(isinstance(v, bool | np.bool_) for v in values)
        array = np.asarray(values, dtype=object if mixed else None)
    except (TypeError, ValueError):  # ragged nesting
        array = None
    if array is None or array.ndim != 1:
        shape = "a ragged sequence" if array is None else f"an array of shape {array.shape}"
        raise ValueError(f"{where} must be a 1-D sequence of {what}, got {shape}")
    return array


def _entry(array: np.ndarray, index: int) -> Any:
    """Entry ``index`` as Python shows it in an error (``7``, ``1.5``, ``True``, not ``np.int64(7)``)."""
    item = array[index]
    return item.item() if isinstance(item, np.generic) else item


def _first_outside(values: np.ndarray, low: int, high: int) -> int | None:
    """The index of the first entry that is not an integer in [low, high] (bools and floats are not)."""
    if values.dtype.kind in "iu":
        bad = np.flatnonzero((values < low) | (values > high))
        return int(bad[0]) if len(bad) else None
    return next((i for i, v in enumerate(values.tolist()) if not (is_int(v) and low <= v <= high)), None)


def _coordinates(coordinates: Any) -> np.ndarray:
    try:
        array = np.array(coordinates, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("coordinates must be a [nodes, 2] array of numbers (x, y per node)") from None
    if array.ndim != 2 or array.shape[1] != 2 or len(array) == 0:
        raise ValueError(f"coordinates must be a [nodes, 2] array of numbers (x, y per node), got shape {array.shape}")
    if len(array) > NODES.value:
        fail("the number of nodes", f"at most {NODES.value} (masp's limit on {NODES.counts})", len(array))
    bad = np.flatnonzero(~np.isfinite(array).all(axis=1))
    if len(bad):
        fail(f"the coordinates of node {bad[0]}", "finite numbers", array[bad[0]].tolist())
    return array


def _node_ids(role: str, values: Any, num_nodes: int) -> np.ndarray:
    array = _array(f"{role}s", values, "node ids")
    if len(array) > EDGES.value:
        fail("the number of edges", f"at most {EDGES.value} (masp's limit on {EDGES.counts})", len(array))
    bad = _first_outside(array, 0, num_nodes - 1)
    if bad is not None:
        fail(f"the {role} of edge {bad}", _node_range(num_nodes), _entry(array, bad))
    return array.astype(np.int32)


def _times(values: Any, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
    array = _array("times", values, "travel times")
    if len(array) != len(sources):
        raise ValueError(f"times must have one entry per edge ({len(sources)}), got {len(array)}")
    bad = _first_outside(array, 1, EDGE_TIME.value)
    if bad is not None:
        value = _entry(array, bad)
        limit = f" (masp's limit on {EDGE_TIME.counts})" if is_int(value) and value > EDGE_TIME.value else ""
        fail(
            f"the travel time of edge {bad} ({sources[bad]} -> {targets[bad]})",
            f"an integer number of steps in [1, {EDGE_TIME.value}]{limit}",
            value,
        )
    return array.astype(np.int32)


def _refuse_duplicates(sources: np.ndarray, targets: np.ndarray, order: np.ndarray) -> None:
    """Edges sorted by (source, target); ``order`` their places as given, named in the error."""
    repeats = np.flatnonzero((sources[1:] == sources[:-1]) & (targets[1:] == targets[:-1]))
    if len(repeats):
        at = int(repeats[0])
        first, second = sorted((int(order[at]), int(order[at + 1])))
        raise ValueError(
            f"edges {first} and {second} both go from node {sources[at]} to node {targets[at]}: "
            "a network takes one edge per ordered pair of nodes (keep the faster)"
        )


def _refuse_unreachable(num_nodes: int, sources: np.ndarray, targets: np.ndarray) -> None:
    """A ValueError naming one pair of nodes the first cannot reach, and the strongly connected components."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    graph = csr_matrix((np.ones(len(sources), np.int8), (sources, targets)), shape=(num_nodes, num_nodes))
    count, labels = connected_components(graph, directed=True, connection="strong")
    if count == 1:
        return
    unreached = np.setdiff1d(np.arange(num_nodes), breadth_first_order(graph, 0, return_predecessors=False))
    if len(unreached):
        pair = (0, int(unreached[0]))
    else:  # node 0 reaches all: some node cannot reach node 0
        unreaching = breadth_first_order(graph.T.tocsr(), 0, return_predecessors=False)
        pair = (int(np.setdiff1d(np.arange(num_nodes), unreaching)[0]), 0)
    sizes = sorted(np.bincount(labels).tolist(), reverse=True)
    shown = ", ".join(map(str, sizes[:SHOWN_COMPONENTS])) + (", ..." if count > SHOWN_COMPONENTS else "")
    raise ValueError(
        f"every node of a network must reach every other: node {pair[0]} cannot reach node {pair[1]} "
        f"({count} strongly connected components, of sizes {shown})"
    )


def _names(names: Sequence[str] | None, num_nodes: int) -> tuple[str, ...] | None:
    if names is None:
        return None
    if isinstance(names, str) or not isinstance(names, Sequence) or len(names) != num_nodes:
        shown = len(names) if isinstance(names, Sequence) and not isinstance(names, str) else type(names).__name__
        fail("names", f"a sequence of one name per node ({num_nodes})", shown)
    seen: dict[str, int] = {}
    for index, name in enumerate(names):
        if not (isinstance(name, str) and name):
            fail(f"names[{index}]", "a non-empty string", name)
        if name in seen:
            raise ValueError(f"names[{index}] repeats names[{seen[name]}] ({name!r}): node names must be distinct")
        seen[name] = index
    return tuple(names)
