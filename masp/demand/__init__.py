"""Demand: the requests a fleet serves, from trip tables snapped to a road network (``read_trips``).

Below the envs and above the networks: it knows a network's nodes and coordinates, not any env."""

from .trips import Trips, read_trips

__all__ = ["Trips", "read_trips"]
