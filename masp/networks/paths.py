"""The all-pairs tables of a network: shortest travel times and next hops, computed in bulk.

Travel times come from ``scipy.sparse.csgraph.dijkstra``: Dijkstra from every source, in C, on the sparse
graph (the edge times are positive, so Johnson's reweighting buys nothing). Next hops are not read off
scipy's predecessor matrix: it names the node *before* ``v`` (the node after ``u`` needs the reversed graph),
and among equal shortest ways it keeps whichever Dijkstra settled first, a rule of its heap rather than one
masp can state. They follow from the times instead, by one rule: the next hop from ``u`` to ``v`` is ``v``
when the edge ``u -> v`` is a shortest way, else the lowest-numbered ``w`` with an edge ``u -> w`` and
``time(u, w) + T[w, v] == T[u, v]`` (``u`` itself when ``u == v``), found for all pairs at once in O(E·V)
numpy work.

Both are done in blocks of rows of at most ``BLOCK_BYTES`` of scratch, so the peak memory is the two
tables and one block (``table_bytes``)."""

from __future__ import annotations

import numpy as np

BLOCK_BYTES = 64 * 1024**2  # scratch of one block of rows: Dijkstra's float64 rows, the next hops' int64 keys


def time_dtype(num_nodes: int, longest_edge: int) -> np.dtype:
    """int32 when every shortest time fits (a shortest way has at most ``num_nodes - 1`` edges), else int64."""
    return np.dtype(np.int32 if (num_nodes - 1) * longest_edge < 2**31 else np.int64)


def table_bytes(num_nodes: int, longest_edge: int) -> int:
    """The memory ``all_pairs`` takes at its peak: the [V, V] times and int32 next hops, and two blocks."""
    return num_nodes**2 * (time_dtype(num_nodes, longest_edge).itemsize + 4) + 2 * BLOCK_BYTES


def all_pairs(
    num_nodes: int, sources: np.ndarray, targets: np.ndarray, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The shortest travel times [V, V] and next hops [V, V] (int32) of a strongly connected network whose
    edges ``sources -> targets`` (sorted by source, then target) take ``times`` steps."""
    from scipy.sparse import csr_matrix  # scipy only where tables are made: importing the package stays light
    from scipy.sparse.csgraph import dijkstra

    graph = csr_matrix((times.astype(np.float64), (sources, targets)), shape=(num_nodes, num_nodes))
    travel = np.empty((num_nodes, num_nodes), time_dtype(num_nodes, int(times.max(initial=0))))
    rows = max(1, BLOCK_BYTES // (8 * num_nodes))
    for start in range(0, num_nodes, rows):
        block = np.arange(start, min(num_nodes, start + rows))
        travel[block] = dijkstra(graph, directed=True, indices=block)  # whole numbers, exact in float64
    return travel, next_hops(travel, sources, targets, times)


def next_hops(travel: np.ndarray, sources: np.ndarray, targets: np.ndarray, times: np.ndarray) -> np.ndarray:
    """``hops[u, v]``: ``v`` when the edge ``u -> v`` is a shortest way, else the lowest-numbered ``w`` after
    ``u`` on one; ``hops[u, u] = u``.

    Each edge ``u -> w`` offers ``times[e] + travel[w, v]`` for every ``v``, ranked ``0`` when ``w == v`` and
    ``w + 1`` otherwise; encoded as the key ``offer * (V + 1) + rank``, the smallest key over ``u``'s edges holds
    both the shortest time and the preferred ``w`` among the edges that reach it. Keys stay below 2**63: offers
    are at most ``V * EDGE_TIME`` (1e12) and ranks at most ``V`` (1e6)."""
    num_nodes = len(travel)
    hops = np.empty((num_nodes, num_nodes), np.int32)
    first_edge = np.searchsorted(sources, np.arange(num_nodes + 1))  # u's edges: first_edge[u] ... first_edge[u+1]
    budget = max(1, BLOCK_BYTES // (32 * num_nodes))  # edges per block: offers, ranks, keys, all int64
    start = 0 if len(targets) else num_nodes  # one node alone has no edges and only its own hop
    while start < num_nodes:
        stop = int(np.searchsorted(first_edge, first_edge[start] + budget, "right")) - 1
        stop = min(num_nodes, max(start + 1, stop))
        edges = slice(first_edge[start], first_edge[stop])
        nexts = targets[edges, None].astype(np.int64)
        offers = times[edges, None].astype(np.int64) + travel[targets[edges]]
        keys = offers * (num_nodes + 1) + np.where(nexts == np.arange(num_nodes), 0, nexts + 1)
        # every node of a strongly connected network has an edge out, so no group is empty
        best = np.minimum.reduceat(keys, first_edge[start:stop] - first_edge[start], axis=0) % (num_nodes + 1) - 1
        hops[start:stop] = np.where(best < 0, np.arange(num_nodes), best)
        start = stop
    np.fill_diagonal(hops, np.arange(num_nodes))
    return hops
