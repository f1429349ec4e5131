"""The trip-table reader (masp.demand.read_trips) on the sample masp ships in the TLC yellow schema and on small
hand-made tables: times in steps from the window's start, places snapped to the nearest node, the window, the
sampling fraction, the counts, and every malformed row refused naming its line."""

from __future__ import annotations

import numpy as np
import pytest

from masp.data import data_path
from masp.demand import read_trips
from masp.demand.generator import NodeDemand, node_weights
from masp.demand.sample import read_zones, write_sample
from masp.networks import RoadNetwork, random_network

NETWORK = random_network(60, seed=5)
# Four nodes on a line at x = 0, 1, 2, 3 (y = 0), both ways one step: a point snaps to the nearest x.
LINE = RoadNetwork.from_edges(
    [(0, 0), (1, 0), (2, 0), (3, 0)], [(a, b, 1) for a in range(4) for b in range(4) if abs(a - b) == 1]
)
SAMPLE, ZONES = data_path("trips/yellow_tripdata_sample.csv"), data_path("trips/zones_sample.csv")


def table(tmp_path, text: str, name: str = "trips.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_shipped_sample_is_what_masp_writes(tmp_path):
    trips, zones = write_sample(tmp_path)
    assert trips.read_text() == SAMPLE.read_text() and zones.read_text() == ZONES.read_text()
    assert len(SAMPLE.read_text().splitlines()) == 121 and len(read_zones(ZONES)) == 12


def test_the_sample_reads_into_sorted_requests_on_the_network_every_row_counted():
    zones = read_zones(ZONES)
    trips = read_trips(SAMPLE, NETWORK, zones=zones)
    assert trips.rows == trips.in_window == trips.sampled == 120
    assert len(trips) + trips.same_node == 120 and len(trips) > 100
    assert np.all(np.diff(trips.request_step) >= 0) and trips.request_step.max() < 3600 / 30
    assert (trips.origin != trips.destination).all()
    assert str(trips.start) == "2026-01-05 08:00:58"  # the earliest request
    # Every origin is the node nearest its zone's centroid.
    nearest = {z: int(np.argmin(np.linalg.norm(NETWORK.coordinates - xy, axis=1))) for z, xy in zones.items()}
    assert set(trips.origin.tolist()) <= set(nearest.values())


def test_times_become_steps_from_the_start_and_places_snap_to_the_nearest_node(tmp_path):
    path = table(
        tmp_path,
        "request_time,origin_x,origin_y,destination_x,destination_y\n"
        "100,0.2,0.1,2.9,0\n"  # step (100 - 40) // 30 = 2, from node 0 to node 3
        "40,1.6,-0.3,0.4,0\n"  # step 0, from node 2 to node 0
        "99,1.1,0,1.4,0.2\n"  # both ends at node 1: dropped
        "160,3.5,0,0.6,0\n",  # step 4, from node 3 to node 1
    )
    trips = read_trips(path, LINE, step_seconds=30)
    assert (trips.request_step.tolist(), trips.origin.tolist(), trips.destination.tolist()) == (
        [0, 2, 4],
        [2, 0, 3],
        [0, 3, 1],
    )
    assert (trips.start, trips.same_node, trips.rows) == (40.0, 1, 4)
    later = read_trips(path, LINE, step_seconds=30, start=70, hours=0.025)  # seconds [70, 160): 160 is out
    assert (later.request_step.tolist(), later.in_window) == ([1], 2)  # 100 kept, 99 kept and dropped (one node)


def test_the_older_tlc_schema_and_a_projection_are_read(tmp_path):
    path = table(
        tmp_path,
        "pickup_datetime,pickup_longitude,pickup_latitude,dropoff_longitude,dropoff_latitude\n"
        "2016-01-01 00:00:10,20,0,23,0\n2016-01-01 00:01:10,22,0,21,0\n",
    )
    trips = read_trips(path, LINE, step_seconds=60, project=lambda lon, lat: (lon - 20, lat))
    assert (trips.request_step.tolist(), trips.origin.tolist(), trips.destination.tolist()) == ([0, 1], [0, 2], [3, 1])


def test_a_fraction_samples_the_same_requests_for_the_same_seed_and_about_that_share():
    zones = read_zones(ZONES)
    half = read_trips(SAMPLE, NETWORK, zones=zones, fraction=0.5, seed=3)
    again = read_trips(SAMPLE, NETWORK, zones=zones, fraction=0.5, seed=3)
    other = read_trips(SAMPLE, NETWORK, zones=zones, fraction=0.5, seed=4)
    assert np.array_equal(half.origin, again.origin) and not np.array_equal(half.request_step, other.request_step)
    assert 40 <= half.sampled <= 80 and half.in_window == 120


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "request_time,origin_x,origin_y,destination_x,destination_y\n1,0,0,1,0\nsoon,0,0,1,0\n",
            "line 3: request_time",
        ),
        (
            "tpep_pickup_datetime,origin_x,origin_y,destination_x,destination_y\n2026-01-01 08:00,0,0,1,0\n"
            "yesterday,0,0,1,0\n",
            "line 3: tpep_pickup_datetime 'yesterday'",
        ),
        ("request_time,origin_x,origin_y,destination_x,destination_y\n1,0,0,1,0\n2,0,,1,0\n", "line 3: origin_y ''"),
        ("request_time,PULocationID,DOLocationID\n1,1,2\n2,1,99\n", "line 3: DOLocationID '99' is not a zone"),
        ("request_time,origin_x\n1,0\n", "no origin and destination columns"),
        ("when,origin_x,origin_y,destination_x,destination_y\n1,0,0,1,0\n", "no request time column"),
    ],
)
def test_a_malformed_row_or_table_is_refused_in_one_line_naming_where(tmp_path, text, message):
    with pytest.raises(ValueError, match=message):
        read_trips(table(tmp_path, text), LINE, zones={1: (0.0, 0.0), 2: (1.0, 0.0)})


def test_bad_arguments_are_refused_before_reading(tmp_path):
    path = table(tmp_path, "request_time,origin_x,origin_y,destination_x,destination_y\n1,0,0,1,0\n")
    with pytest.raises(ValueError, match="fraction must be a finite number"):
        read_trips(path, LINE, fraction=0)
    with pytest.raises(ValueError, match="step_seconds must be a finite number"):
        read_trips(path, LINE, step_seconds=-1)
    with pytest.raises(ValueError, match="no such file"):
        read_trips(tmp_path / "missing.csv", LINE)
    with pytest.raises(ValueError, match=r"trip table must be a \.csv or \.parquet file"):
        read_trips(tmp_path / "trips.txt", LINE)
    with pytest.raises(ValueError, match="its places are zone ids"):
        read_trips(SAMPLE, NETWORK)


# -- drawn demand over a network -------------------------------------------------------------


def test_node_weights_sum_what_stands_nearest_each_node():
    weights = node_weights(LINE, [(0.1, 0), (0.4, 0.3), (2.6, 0), (9, 9)], [1.0, 2.0, 5.0, 0.5])
    assert weights.tolist() == [3.0, 0.0, 0.0, 5.5]  # (9, 9) is nearest node 3 at (3, 0)
    assert node_weights(LINE, [(1, 0)]).tolist() == [0.0, 1.0, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"weights must be 2 finite numbers >= 0"):
        node_weights(LINE, [(0, 0), (1, 0)], [1.0, -1.0])


def test_drawn_requests_follow_the_weights_and_the_hourly_profile():
    weights = np.array([0.0, 1.0, 3.0, 0.0])  # only nodes 1 and 2 make or take trips
    profile = (1.0,) * 8 + (3.0,) + (1.0,) * 15  # 08:00-09:00 three times as busy as any other hour
    demand = NodeDemand(weights, rate=2.0, step_seconds=60, profile=profile, start_hour=6.5)
    rates = demand.rates(120)  # 06:30 .. 08:30
    assert rates[:30].tolist() == pytest.approx([2.0 / (26 / 24)] * 30)  # the profile's mean factor is 26 / 24
    assert rates[90:].tolist() == pytest.approx([3 * 2.0 / (26 / 24)] * 30)
    times, origins, destinations = demand.draw(np.random.default_rng(7), 120)
    again = demand.draw(np.random.default_rng(7), 120)
    assert all(np.array_equal(a, b) for a, b in zip((times, origins, destinations), again))
    assert np.all(np.diff(times) >= 0) and (origins != destinations).all()
    assert set(origins.tolist()) <= {1, 2} and set(destinations.tolist()) <= {1, 2}
    late = (times >= 90).sum() / 30  # requests per step after 08:00
    early = (times < 30).sum() / 30
    assert late > 2 * early  # three times the rate, with room for the draw's noise


def test_a_bad_demand_is_refused_in_one_line():
    with pytest.raises(ValueError, match="weights must be finite numbers >= 0 per node, at least two"):
        NodeDemand(np.array([0.0, 1.0, 0.0]), rate=1.0)
    with pytest.raises(ValueError, match="rate must be a finite number"):
        NodeDemand(np.ones(3), rate=0)
    with pytest.raises(ValueError, match="profile must be 24 finite factors"):
        NodeDemand(np.ones(3), rate=1.0, profile=(1.0,) * 23)
    with pytest.raises(ValueError, match="over masp's limit"):
        NodeDemand(np.ones(3), rate=1e6).draw(np.random.default_rng(0), 100)
    with pytest.raises(ValueError, match="steps must be"):
        NodeDemand(np.ones(3), rate=1.0).draw(np.random.default_rng(0), 10**12)


# -- the array core playing a drawn demand ---------------------------------------------------


def test_the_core_plays_a_node_demand_each_copy_from_its_own_seed():
    from masp.envs import shuttle_v0

    network = random_network(40, seed=2)
    weights = np.zeros(network.num_nodes)
    weights[[3, 7, 11]] = [1.0, 2.0, 1.0]  # requests start and end at these three nodes only
    demand = NodeDemand(weights, rate=0.5, step_seconds=30, profile=(1.0,) * 24)
    options = {"task": "fleet_n4", "network": network, "node_demand": demand, "poisson_horizon": 40, "max_cycles": 300}
    envs = shuttle_v0.vector_env(num_envs=3, **options)
    envs.reset(seed=10)
    state = envs._state
    for b in range(3):
        times, origins, destinations = demand.draw(np.random.default_rng(10 + b), 40)
        k = int(state.n_requests[b])
        assert k == len(times) > 0
        assert state.request_time[b, :k].tolist() == (times + 1).tolist()  # made from step 1 on
        assert (state.origin[b, :k].tolist(), state.destination[b, :k].tolist()) == (
            origins.tolist(),
            destinations.tolist(),
        )
    rng, served = np.random.default_rng(0), {}
    observations = envs.reset(seed=10)[0]
    for _ in range(300):
        observations, _, _, _, infos = envs.step(
            (rng.random(observations["action_mask"].shape) * observations["action_mask"]).argmax(-1)
        )
        for b, episode in zip(infos["ended"].tolist(), infos["episode"]):
            served.setdefault(b, episode["metrics"])
    assert all(m["served"] + m["unserved"] == m["requests"] for m in served.values()) and served
    face = shuttle_v0.parallel_env(**options)
    face.reset(seed=10)
    assert {p.origin for p in face.world.passengers} <= {3, 7, 11}


def test_a_node_demand_is_refused_in_one_line_where_it_does_not_fit():
    from masp.envs import shuttle_v0

    network = random_network(40, seed=2)
    demand = NodeDemand(np.ones(network.num_nodes), rate=1.0)
    with pytest.raises(ValueError, match="node_demand needs a network"):
        shuttle_v0.vector_env(task="fleet_n4", node_demand=demand)
    with pytest.raises(ValueError, match="node_demand must be weights for the network's 40 nodes"):
        shuttle_v0.vector_env(task="fleet_n4", network=network, node_demand=NodeDemand(np.ones(5), rate=1.0))
    with pytest.raises(ValueError, match="leave out poisson_rate"):
        shuttle_v0.vector_env(task="fleet_n4", network=network, node_demand=demand, poisson_rate=0.3)
    with pytest.raises(ValueError, match=r"node_demand expects \d+ requests over poisson_horizon=100 steps"):
        shuttle_v0.vector_env(task="fleet_n4", network=network, node_demand=NodeDemand(np.ones(40), rate=10_000.0))
    with pytest.raises(ValueError, match=r"node_demand must be a masp\.demand\.NodeDemand"):
        shuttle_v0.vector_env(task="fleet_n4", network=network, node_demand="uniform")


# -- buildings as node weights (OpenStreetMap, the city extra) ------------------------------


def test_the_helsinki_buildings_weigh_the_nodes_they_stand_nearest():
    from masp.demand.buildings import building_weights
    from masp.networks.osm import EARTH_RADIUS_M, helsinki, helsinki_extract

    osm = helsinki()
    weights = building_weights(osm, helsinki_extract())
    assert weights.shape == (osm.network.num_nodes,) == (166,)
    assert (weights > 0).sum() == 129 and round(weights.sum(), -3) == 1_388_000  # m² of floor, 486 buildings
    lon, lat = osm.centre
    x, y = osm.project([lon, lon, lon + 0.01], [lat, lat + 0.01, lat])
    metres = EARTH_RADIUS_M * np.radians(0.01)
    assert np.allclose(x, [0, 0, metres * np.cos(np.radians(lat))]) and np.allclose(y, [0, metres, 0])
    NodeDemand(weights, rate=1.0)  # a demand can draw from them
    with pytest.raises(ValueError, match="osm must be an OsmNetwork"):
        building_weights(osm.network, helsinki_extract())
