"""What stands at each node of an OpenStreetMap network: its buildings' floor area, read offline with pyrosm, as
the node weights a ``NodeDemand`` draws origins and destinations by (the ``city`` extra).

``building_weights(osm, path)`` reads the buildings of the ``.osm.pbf`` at ``path`` (pyrosm's ``get_buildings``),
weighs each by its footprint in square metres times its ``building:levels`` (one where the tag is missing or not a
number), projects its centroid as the network was projected (``OsmNetwork.project``) and sums the weights at the
nearest nodes (``node_weights``). Map data © OpenStreetMap contributors, ODbL 1.0.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from masp.core.extras import require
from masp.networks.osm import EARTH_RADIUS_M, OsmNetwork

from .generator import node_weights

MAX_LEVELS = 200  # a building:levels tag past this is a typo, read as one level


def building_weights(osm: OsmNetwork, path: str | Path) -> np.ndarray:
    """[V] the floor area (m², footprint x levels) of the buildings of ``path`` nearest each node of ``osm``."""
    if not isinstance(osm, OsmNetwork):
        raise ValueError(f"osm must be an OsmNetwork (masp.networks.osm), got {type(osm).__name__}")
    require("city", "reading OpenStreetMap buildings")
    import pyrosm

    buildings = pyrosm.OSM(str(path)).get_buildings()
    if buildings is None or len(buildings) == 0:
        raise ValueError(f"{path} holds no buildings")
    with warnings.catch_warnings():  # shapes in degrees: exact enough over a building's few metres
        warnings.simplefilter("ignore", UserWarning)
        centroids, square_degrees = buildings.geometry.centroid, buildings.geometry.area.to_numpy(float)
    lat0 = math.radians(float(centroids.y.mean()))
    metres_squared = (EARTH_RADIUS_M * math.pi / 180) ** 2 * math.cos(lat0)  # one square degree, here
    footprint = square_degrees * metres_squared
    x, y = osm.project(centroids.x.to_numpy(float), centroids.y.to_numpy(float))
    return node_weights(osm.network, np.stack([x, y], 1), footprint * _levels(buildings))


def _levels(buildings) -> np.ndarray:
    """Each building's ``building:levels`` as a number in [1, MAX_LEVELS], else 1."""
    import pandas as pd

    if "building:levels" not in buildings.columns:
        return np.ones(len(buildings))
    levels = pd.to_numeric(buildings["building:levels"], errors="coerce").to_numpy(float)
    return np.where(np.isfinite(levels) & (levels >= 1) & (levels <= MAX_LEVELS), levels, 1.0)
