"""Road networks: nodes with coordinates, directed edges with integer travel times in steps, and the
all-pairs shortest travel times and next hops computed once per network (docs/networks.md).

``RoadNetwork`` is any strongly connected network; ``grid(width, height)`` is the env's grid as one;
``random_network(nodes, seed)`` a random one, for tests and benchmarks; ``from_osmnx``, ``from_pbf`` and
``helsinki`` build one from OpenStreetMap (the ``city`` extra).
Nothing here knows the env: the env, the planners and the evaluator build on a network."""

from .grid import GridNetwork, grid
from .network import EDGE_TIME, EDGES, NODES, RoadNetwork
from .osm import OsmNetwork, from_osmnx, from_pbf, helsinki
from .synthetic import random_network
from .travel import MANHATTAN, ManhattanTravel, NetworkTravel, Travel

__all__ = [
    "EDGES",
    "EDGE_TIME",
    "MANHATTAN",
    "NODES",
    "GridNetwork",
    "ManhattanTravel",
    "NetworkTravel",
    "OsmNetwork",
    "RoadNetwork",
    "Travel",
    "from_osmnx",
    "from_pbf",
    "grid",
    "helsinki",
    "random_network",
]
