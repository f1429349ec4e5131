"""Demand: the requests a fleet serves, from trip tables snapped to a road network (``read_trips``), or drawn over
it in proportion to what stands at each node with a time-of-day profile (``NodeDemand``, ``node_weights``).

Below the envs and above the networks: it knows a network's nodes and coordinates, not any env."""

from .generator import NodeDemand, node_weights
from .trips import Trips, read_trips

__all__ = ["NodeDemand", "Trips", "node_weights", "read_trips"]
