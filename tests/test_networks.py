"""masp.networks: road networks checked whole, their all-pairs tables by hand and by property, the grid."""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from masp.core.validation import Limit
from masp.networks import EDGE_TIME, EDGES, NODES, RoadNetwork, grid, paths
from masp.networks import network as network_module
from masp.networks.paths import table_bytes, time_dtype


def points(count: int) -> np.ndarray:
    return np.stack([np.arange(count), np.zeros(count)], axis=1)


def ring(times) -> RoadNetwork:
    """The one-way ring 0 -> 1 -> ... -> 0, edge ``i`` leaving node ``i``."""
    count = len(times)
    return RoadNetwork(points(count), np.arange(count), (np.arange(count) + 1) % count, times)


def refused(message: str):
    return pytest.raises(ValueError, match=f"^{re.escape(message)}$")


# ---- hand-worked tables


def test_a_one_way_ring_of_unequal_times_goes_round():
    net = ring([1, 2, 3, 4])
    assert net.travel_times.tolist() == [[0, 1, 3, 6], [9, 0, 2, 5], [7, 8, 0, 3], [4, 5, 7, 0]]
    assert net.next_hops.tolist() == [[0, 1, 1, 1], [2, 1, 2, 2], [3, 3, 2, 3], [0, 0, 0, 3]]
    assert net.travel_times.dtype == np.int32 and net.next_hops.dtype == np.int32
    assert net.path(1, 0) == [1, 2, 3, 0]
    assert net.path(2, 2) == [2]


def test_a_faster_detour_beats_the_direct_edge():
    # 0 -> 1 takes 10 directly, 3 + 4 through node 2; 1 -> 2 takes 9 directly, 1 + 3 through node 0
    net = RoadNetwork.from_edges(points(3), [(0, 1, 10), (0, 2, 3), (2, 1, 4), (1, 0, 1), (1, 2, 9)])
    assert net.travel_times.tolist() == [[0, 7, 3], [1, 0, 4], [5, 4, 0]]
    assert net.next_hops.tolist() == [[0, 2, 2], [0, 1, 0], [1, 1, 2]]
    assert net.path(0, 1) == [0, 2, 1]
    assert net.edge_time(0, 1) == 10  # the edge itself keeps its time


def test_ties_go_to_the_direct_edge_then_the_lowest_numbered_node():
    # 0 -> 3 takes 2 through 1, through 2, and on its own edge; 4 -> 3 takes 2 through 1 or through 2 only
    edges = [(0, 1, 1), (0, 2, 1), (0, 3, 2), (1, 3, 1), (2, 3, 1), (3, 0, 1), (3, 4, 1), (4, 2, 1), (4, 1, 1)]
    for order in (edges, edges[::-1]):  # the order edges are given in does not matter
        net = RoadNetwork.from_edges(points(5), order)
        assert net.travel_times[0, 3] == 2 and net.next_hops[0, 3] == 3
        assert net.travel_times[4, 3] == 2 and net.next_hops[4, 3] == 1
        assert net.travel_times[4, 0] == 3 and net.next_hops[4, 0] == 1
    # renumbered so that the way through the other node is the lower-numbered one: the choice follows the numbers
    swapped = RoadNetwork.from_edges(points(5), [(0, 2, 1), (0, 1, 1), (2, 3, 1), (1, 3, 1), (3, 0, 1), (3, 4, 1)]
                                     + [(4, 1, 1), (4, 2, 1)])  # fmt: skip
    assert swapped.next_hops[4, 3] == 1 and swapped.next_hops[0, 3] == 1


def test_edges_are_stored_sorted_and_read_only():
    net = RoadNetwork.from_edges(points(3), [(2, 0, 5), (0, 1, 1), (1, 2, 2), (1, 0, 3)], names=["a", "b", "c"])
    assert net.sources.tolist() == [0, 1, 1, 2]
    assert net.targets.tolist() == [1, 0, 2, 0]
    assert net.times.tolist() == [1, 3, 2, 5]
    assert (net.num_nodes, net.num_edges, repr(net)) == (3, 4, "RoadNetwork(3 nodes, 4 edges)")
    assert net.edge_time([2, 1], [0, 2]).tolist() == [5, 2]
    assert net.node_named("c") == 2 and net.names == ("a", "b", "c")
    for table in (net.coordinates, net.times, net.travel_times, net.next_hops):
        with pytest.raises(ValueError, match="read-only"):
            table[0, ...] = 7


def test_one_node_alone_is_a_network():
    net = RoadNetwork(points(1), [], [], [])
    assert net.travel_times.tolist() == [[0]] and net.next_hops.tolist() == [[0]]


def test_the_tables_are_computed_once_on_first_use(monkeypatch):
    calls = []
    real = network_module.all_pairs
    monkeypatch.setattr(network_module, "all_pairs", lambda *args: calls.append(args) or real(*args))
    net = ring([1, 1, 1])
    assert calls == []  # building a network computes no table
    first = net.travel_times
    assert net.next_hops is net.next_hops and net.travel_times is first
    assert len(calls) == 1


def test_times_are_int64_only_where_int32_could_overflow():
    assert time_dtype(2148, 1_000_000) == np.int32  # 2147 edges of 1e6 steps: 2.147e9 < 2**31
    assert time_dtype(2149, 1_000_000) == np.int64
    assert table_bytes(100, 1) == 100**2 * 8 + 2 * 64 * 1024**2
    net = ring([1_000_000] * 2149)
    assert net.travel_times.dtype == np.int64 and net.travel_times[1, 0] == 2148 * 1_000_000


# ---- properties


def random_network(seed: int) -> tuple[RoadNetwork, np.ndarray]:
    """A random strongly connected network (a ring through a random order of the nodes, plus random edges)
    and its dense [V, V] edge times (0: no edge)."""
    rng = np.random.default_rng(seed)
    count = int(rng.integers(2, 13))
    weights = np.zeros((count, count), np.int64)
    order = rng.permutation(count)
    weights[order, np.roll(order, -1)] = rng.integers(1, 6, count)
    extra = (rng.random((count, count)) < 0.3) & (weights == 0) & ~np.eye(count, dtype=bool)
    weights[extra] = rng.integers(1, 6, int(extra.sum()))
    sources, targets = np.nonzero(weights)
    shuffle = rng.permutation(len(sources))
    net = RoadNetwork(rng.random((count, 2)), sources[shuffle], targets[shuffle], weights[sources, targets][shuffle])
    return net, weights


def floyd_warshall(weights: np.ndarray) -> np.ndarray:
    times = np.where(weights > 0, weights, np.iinfo(np.int64).max // 4)
    np.fill_diagonal(times, 0)
    for via in range(len(times)):
        times = np.minimum(times, times[:, via, None] + times[None, via, :])
    return times


@given(st.integers(0, 2**32 - 1))
def test_random_networks_tables_are_shortest_ways_and_follow_the_tie_rule(seed):
    net, weights = random_network(seed)
    times, hops = net.travel_times, net.next_hops
    assert times.tolist() == floyd_warshall(weights).tolist()
    count = net.num_nodes
    for u in range(count):
        for v in range(count):
            if u == v:
                assert hops[u, v] == u
                continue
            through = [w for w in range(count) if weights[u, w] and weights[u, w] + times[w, v] == times[u, v]]
            assert hops[u, v] == (v if v in through else min(through))
            way = net.path(u, v)
            assert way[0] == u and way[-1] == v
            assert sum(net.edge_time(a, b) for a, b in itertools.pairwise(way)) == times[u, v]


def test_tables_made_in_small_blocks_of_rows_are_the_same(monkeypatch):
    whole = [random_network(seed)[0] for seed in range(20)] + [grid(6, 4)]
    expected = [(net.travel_times.copy(), net.next_hops.copy()) for net in whole]
    for net, (times, hops) in zip(whole, expected, strict=True):
        for edges in (1, 3, 7):  # per block of next hops (a node's edges at least); 4x as many rows of times
            monkeypatch.setattr(paths, "BLOCK_BYTES", 32 * net.num_nodes * edges)
            again = paths.all_pairs(net.num_nodes, net.sources, net.targets, net.times)
            assert (again[0] == times).all() and (again[1] == hops).all()


def test_grid_travel_times_are_manhattan_distances():
    net = grid(7, 5)
    x, y = net.coordinates.T
    manhattan = np.abs(x[:, None] - x[None, :]) + np.abs(y[:, None] - y[None, :])
    assert (net.travel_times == manhattan).all()
    rng = np.random.default_rng(3)
    big = grid(40, 30)
    for u, v in rng.integers(0, 1200, (200, 2)):
        (ux, uy), (vx, vy) = big.cell_of(u), big.cell_of(v)
        assert big.travel_times[u, v] == abs(ux - vx) + abs(uy - vy)
        hop = big.next_hops[u, v]
        assert u == v or big.edge_time(u, hop) + big.travel_times[hop, v] == big.travel_times[u, v]


def test_grid_numbers_cells_row_by_row_and_moves_to_the_lowest_neighbour_first():
    net = grid(3, 2)
    assert (net.width, net.height, net.num_nodes, net.num_edges, repr(net)) == (3, 2, 6, 14, "GridNetwork(3 x 2)")
    assert [net.cell_of(node) for node in range(6)] == [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1)]
    assert [net.node_of(net.cell_of(node)) for node in range(6)] == list(range(6))
    assert net.node_of(np.array([2, 1])) == 5 and net.coordinates[5].tolist() == [2.0, 1.0]
    # from (0, 0) to (2, 1): right (node 1) before up (node 3); from (2, 1) to (0, 0): down (2) before left (4)
    assert net.path(0, 5) == [0, 1, 2, 5]
    assert net.path(5, 0) == [5, 2, 1, 0]
    assert (net.times == 1).all()


# ---- refusals, each in one line naming what is wrong


STEPS = "must be an integer number of steps in [1, 1000000]"


@pytest.mark.parametrize(
    ("times", "message"),
    [
        ([1, 0, 1], f"the travel time of edge 1 (1 -> 2) {STEPS}, got 0"),
        ([1, 1, -2], f"the travel time of edge 2 (2 -> 0) {STEPS}, got -2"),
        ([1.5, 1, 1], f"the travel time of edge 0 (0 -> 1) {STEPS}, got 1.5"),
        ([1, 2.0, 1], f"the travel time of edge 0 (0 -> 1) {STEPS}, got 1.0"),  # floats all: 1.0 is first
        ([1, True, 1], f"the travel time of edge 1 (1 -> 2) {STEPS}, got True"),
        (np.ones(3, bool), f"the travel time of edge 0 (0 -> 1) {STEPS}, got True"),
        ([1, 1, 2_000_000], f"the travel time of edge 2 (2 -> 0) {STEPS} (masp's limit on {EDGE_TIME.counts}), got "
         "2000000"),
    ],
)  # fmt: skip
def test_a_travel_time_that_is_not_a_whole_positive_number_of_steps_is_refused(times, message):
    with refused(message):
        ring(times)


def test_refusals_name_the_edge_or_node_at_fault():
    cases = {
        "the target of edge 2 must be a node id in [0, 2] (the network has 3 nodes), got 7":
            lambda: RoadNetwork(points(3), [0, 1, 2], [1, 2, 7], [1, 1, 1]),
        "the source of edge 0 must be a node id in [0, 2] (the network has 3 nodes), got -1":
            lambda: RoadNetwork(points(3), [-1, 1, 2], [1, 2, 0], [1, 1, 1]),
        "the source of edge 0 must be a node id in [0, 2] (the network has 3 nodes), got 0.0":
            lambda: RoadNetwork(points(3), [0.0, 1.0], [1, 2], [1, 1]),
        "edge 1 goes from node 1 to itself: an edge joins two different nodes":
            lambda: RoadNetwork(points(2), [0, 1, 1], [1, 1, 0], [1, 1, 1]),
        "edges 0 and 2 both go from node 0 to node 1: a network takes one edge per ordered pair of nodes "
        "(keep the faster)":
            lambda: RoadNetwork.from_edges(points(2), [(0, 1, 2), (1, 0, 1), (0, 1, 5)]),
        "sources and targets must have one entry per edge, got 3 and 2":
            lambda: RoadNetwork(points(3), [0, 1, 2], [1, 2], [1, 1]),
        "times must have one entry per edge (3), got 2": lambda: RoadNetwork(points(3), [0, 1, 2], [1, 2, 0], [1, 1]),
        "sources must be a 1-D sequence of node ids, got an array of shape (1, 2)":
            lambda: RoadNetwork(points(2), [[0, 1]], [1, 0], [1, 1]),
        "edge 1 must be a (source, target, travel time) triple, got (1, 0)":
            lambda: RoadNetwork.from_edges(points(2), [(0, 1, 1), (1, 0)]),
        "coordinates must be a [nodes, 2] array of numbers (x, y per node), got shape (3, 3)":
            lambda: RoadNetwork(np.zeros((3, 3)), [], [], []),
        "coordinates must be a [nodes, 2] array of numbers (x, y per node), got shape (0, 2)":
            lambda: RoadNetwork(np.zeros((0, 2)), [], [], []),
        "the coordinates of node 1 must be finite numbers, got [nan, 0.0]":
            lambda: RoadNetwork([[0, 0], [np.nan, 0]], [0, 1], [1, 0], [1, 1]),
        "names must be a sequence of one name per node (2), got 1":
            lambda: RoadNetwork(points(2), [0, 1], [1, 0], [1, 1], names=["a"]),
        "names[1] repeats names[0] ('a'): node names must be distinct":
            lambda: RoadNetwork(points(2), [0, 1], [1, 0], [1, 1], names=["a", "a"]),
        "names[0] must be a non-empty string, got ''":
            lambda: RoadNetwork(points(2), [0, 1], [1, 0], [1, 1], names=["", "b"]),
    }  # fmt: skip
    for message, build in cases.items():
        with refused(message):
            build()


@pytest.mark.parametrize(
    ("edges", "count", "message"),
    [
        # 0 reaches 1 and 2, but neither comes back
        ([(0, 1, 1), (1, 2, 1), (2, 1, 1)], 3, "node 1 cannot reach node 0 (2 {SCC}, of sizes 2, 1)"),
        # two rings apart
        ([(0, 1, 1), (1, 0, 1), (2, 3, 1), (3, 2, 1)], 4, "node 0 cannot reach node 2 (2 {SCC}, of sizes 2, 2)"),
        ([], 7, "node 0 cannot reach node 1 (7 {SCC}, of sizes 1, 1, 1, 1, 1, ...)"),
    ],
)  # fmt: skip
def test_a_network_whose_nodes_cannot_all_reach_each_other_is_refused(edges, count, message):
    message = message.format(SCC="strongly connected components")
    with refused(f"every node of a network must reach every other: {message}"):
        RoadNetwork.from_edges(points(count), edges)


def test_sizes_are_bounded_and_the_tables_memory_checked_before_allocation(monkeypatch):
    assert (NODES.value, EDGES.value, EDGE_TIME.value) == (1_000_000, 10_000_000, 1_000_000)
    monkeypatch.setattr(network_module, "NODES", Limit(4, NODES.counts))
    monkeypatch.setattr(network_module, "EDGES", Limit(3, EDGES.counts))
    with refused("the number of nodes must be at most 4 (masp's limit on nodes of one road network), got 5"):
        ring([1] * 5)
    with refused("the number of edges must be at most 3 (masp's limit on edges of one road network), got 4"):
        ring([1] * 4)
    monkeypatch.undo()
    calls = []
    monkeypatch.setattr(network_module, "all_pairs", lambda *args: calls.append(args))
    big = ring([1] * 17_000)  # 17000**2 * (4 + 4) bytes and two 64 MiB blocks: 2.28 GiB
    with refused(
        "nodes=17000: the network's all-pairs travel times and next hops would take about 2.28 GiB, "
        "more than masp's limit of 2 GiB (lower it)"
    ):
        _ = big.next_hops
    assert calls == []


def test_nodes_are_checked_where_they_are_named():
    net = ring([1, 1, 1])
    assert net.check_node(np.int64(2), "request 3's origin") == 2
    for bad in (3, -1, True, 1.0, "1"):
        with refused(f"request 3's origin must be a node id in [0, 2] (the network has 3 nodes), got {bad!r}"):
            net.check_node(bad, "request 3's origin")
    assert net.check_nodes([[0, 2], [1, 1]], "origins").tolist() == [[0, 2], [1, 1]]
    with refused("origins[1, 0] must be a node id in [0, 2] (the network has 3 nodes), got 5"):
        net.check_nodes([[0, 2], [5, 1]], "origins")
    with refused("no edge goes from node 0 to node 2"):
        net.edge_time([0, 1], [1, 2]) + net.edge_time(0, 2)
    with refused("target must be a node id in [0, 2] (the network has 3 nodes), got 3"):
        net.edge_time(2, 3)
    with refused("target must be a node id in [0, 2] (the network has 3 nodes), got 9"):
        net.path(0, 9)
    with refused("no node of this network is called 'depot'"):
        RoadNetwork(points(2), [0, 1], [1, 0], [1, 1], names=["a", "b"]).node_named("depot")
    with refused("this network's nodes have no names, so none is called 'depot'"):
        net.node_named("depot")


def test_grid_refuses_sizes_and_cells_outside_it():
    net = grid(10, 10)
    with refused("cell must be an (x, y) pair of integers in [0, 9] x [0, 9], got (10, 0)"):
        net.node_of((10, 0))
    with refused("cell must be an (x, y) pair of integers in [0, 9] x [0, 9], got (1.0, 2)"):
        net.node_of([1.0, 2])
    with refused("node must be a node id in [0, 99] (the network has 100 nodes), got 100"):
        net.cell_of(100)
    with refused("width must be an integer >= 1, got 0"):
        grid(0, 3)
    with refused("height must be an integer >= 1, got 2.5"):
        grid(3, 2.5)
    with refused("width * height must be at most 1000000 (masp's limit on nodes of one road network), got 2000000"):
        grid(2000, 1000)
