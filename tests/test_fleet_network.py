"""The array fleet core on road networks (masp/envs/fleet/network_motion.py, network_observation.py): the
position tables by hand, the motion rule against the network's tables, and whole random episodes on random
networks checked at every step (capacity, every request in exactly one place, the clocks, the metrics'
counts, the spaces); the grid as a network; random_network; the refusals."""

from __future__ import annotations

import re

import numpy as np
import pytest

from masp.envs import shuttle_v0
from masp.envs.fleet import network_motion as network_motion_module
from masp.envs.fleet import network_observation
from masp.envs.fleet.demand import draw_trips, request_times
from masp.envs.fleet.network_motion import network_motion, position_count
from masp.networks import RoadNetwork, grid, random_network


def ring() -> RoadNetwork:
    """A one-way ring of four nodes whose edges take 1, 2, 3 and 4 steps."""
    return RoadNetwork.from_edges([(0, 0), (1, 0), (1, 1), (0, 1)], [(0, 1, 1), (1, 2, 2), (2, 3, 3), (3, 0, 4)])


def refused(message: str):
    return pytest.raises(ValueError, match=f"^{re.escape(message)}$")


def random_actions(masks: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return (rng.random(masks.shape) * masks).argmax(-1)


# -- random_network ------------------------------------------------------------------------------------
def test_random_network_is_strongly_connected_seeded_and_within_its_bounds():
    for nodes in (2, 3, 17, 200):
        net = random_network(nodes, seed=nodes, longest=7)
        assert net.num_nodes == nodes and (net.travel_times >= 0).all()  # built: every node reaches every other
        assert net.times.min() >= 1 and net.times.max() <= 7
        assert (net.coordinates >= 0).all() and (net.coordinates <= 1).all()
        again = random_network(nodes, seed=nodes, longest=7)
        assert (again.sources == net.sources).all() and (again.times == net.times).all()
    assert random_network(50, seed=0, chords=0).num_edges == 50  # the ring alone
    assert random_network(50, seed=0).num_edges > 100  # with chords: shortcuts


def test_random_network_refuses_a_network_of_one_node():
    with refused("nodes must be an integer >= 2, got 1"):
        random_network(1, seed=0)


# -- the position tables and the motion rule -----------------------------------------------------------
def test_the_position_tables_of_a_ring_by_hand():
    motion = network_motion(ring())
    assert motion.num_positions == position_count(ring()) == 4 + 0 + 1 + 2 + 3
    # positions 4 (edge 1 -> 2), 5, 6 (edge 2 -> 3), 7, 8, 9 (edge 3 -> 0)
    assert motion.node_at.tolist() == [0, 1, 2, 3, -1, -1, -1, -1, -1, -1]
    assert motion.reaches.tolist() == [0, 1, 2, 3, 2, 3, 3, 0, 0, 0]
    assert motion.steps_left.tolist() == [0, 0, 0, 0, 1, 2, 1, 3, 2, 1]
    assert motion.ahead.tolist() == [0, 1, 2, 3, 2, 6, 3, 8, 9, 0]
    assert motion.entry.tolist() == [1, 4, 5, 7]  # the edge of one step arrives at once
    assert motion.coordinates[4].tolist() == [1.0, 0.5] and motion.coordinates[8].tolist() == [0.0, 0.5]
    assert network_motion(ring()) is not motion and network_motion(motion_net := ring()) is network_motion(motion_net)


def test_a_vehicle_inside_an_edge_follows_it_whatever_its_target_and_one_at_its_target_stays():
    net = random_network(30, seed=1, longest=6)
    motion = network_motion(net)
    inner = np.arange(net.num_nodes, motion.num_positions)
    for target in (0, 7, 29):
        targets = np.full(len(inner), target)
        assert (motion.step(inner, targets) == motion.ahead[inner]).all()
    nodes = np.arange(net.num_nodes)
    assert (motion.step(nodes, nodes) == nodes).all()


def test_a_vehicle_at_a_node_enters_the_edge_toward_the_next_hop():
    net = random_network(40, seed=2, longest=4)
    motion = network_motion(net)
    u, v = np.meshgrid(np.arange(40), np.arange(40), indexing="ij")
    u, v = u[u != v], v[u != v]
    after = motion.step(u, v)
    hop = net.next_hops[u, v]
    arrived = motion.node_at[after] >= 0
    assert (motion.node_at[after][arrived] == hop[arrived]).all()  # an edge of one step: at the hop at once
    assert (net.edge_time(u[arrived], hop[arrived]) == 1).all()
    assert (motion.reaches[after] == hop).all() and (motion.steps_left[after] == net.edge_time(u, hop) - 1).all()


def test_a_vehicle_reaches_a_held_target_in_exactly_its_eta():
    net = random_network(25, seed=3, longest=5)
    motion = network_motion(net)
    rng = np.random.default_rng(0)
    position = rng.integers(0, motion.num_positions, 400)
    target = rng.integers(0, net.num_nodes, 400)
    eta = motion.eta(position, target)
    for step in range(int(eta.max()) + 1):
        assert ((position == target) == (eta <= step)).all()
        position = motion.step(position, target)


# -- whole episodes on random networks ------------------------------------------------------------------
def _check_step(env, before: dict, after_positions: np.ndarray, motion) -> None:
    """The invariants between one step's state before (``before``) and after."""
    state, config = env._state, env.config
    seats = state.seats
    riding = seats >= 0
    for b in range(env.num_envs):
        onboard, waiting = seats[b][riding[b]], state.waiting[b, : state.n_waiting[b]]
        present = np.concatenate([onboard, waiting])
        assert len(np.unique(present)) == len(present)  # nobody twice
        assert (present < state.released[b]).all() and (state.waiting[b, state.n_waiting[b] :] == -1).all()
        assert state.released[b] - len(present) == state.served[b]  # every request made is in one place
        assert (state.pickup_time[b, onboard] >= state.request_time[b, onboard]).all()
        assert (state.pickup_time[b, onboard] <= state.t[b]).all()
    assert (riding.sum(-1) <= config.capacity).all()
    inner = motion.node_at[before["position"]] < 0
    assert (after_positions[inner] == motion.ahead[before["position"][inner]]).all()  # no turning on an edge
    # new riders boarded at their origin, at a node; riders who left did so at their destination, at a node
    node = motion.node_at[after_positions]
    boarded = riding & ~np.isin(seats, before["seats"])
    b, n, s = np.nonzero(boarded)
    assert (state.origin[b, seats[b, n, s]] == node[b, n]).all()
    left = before["seats"] >= 0
    b, n, s = np.nonzero(left & (seats != before["seats"]))
    p = before["seats"][b, n, s]
    assert (state.destination[b, p] == node[b, n]).all()
    assert (state.t[b] - state.pickup_time[b, p] >= 1).all()


@pytest.mark.parametrize("case", range(6))
def test_random_fleets_on_random_networks_keep_every_invariant(case):
    rng = np.random.default_rng(case)
    net = random_network(int(rng.integers(2, 60)), seed=case, longest=int(rng.integers(1, 6)))
    options = {
        "n_shuttles": int(rng.integers(1, 6)),
        "capacity": int(rng.integers(1, 4)),
        "max_waiting_observed": int(rng.integers(1, 5)),
        "max_onboard_observed": int(rng.integers(1, 5)),
        "state_future_requests": int(rng.integers(0, 3)),
        "reward_sharing": ("team", "individual")[case % 2],
        "max_cycles": 60,
        "poisson_horizon": 30,
        "poisson_rate": float(rng.uniform(0.1, 1.5)),
        "max_ride": (None, 4)[case % 2],
    }
    if case == 2:  # the paper's schedule: requests at t = 0, then one every few steps
        options.update(demand="paper", initial_requests=3, request_interval=4, total_requests=12)
    env = shuttle_v0.vector_env(task="fleet_n4", num_envs=3, network=net, **options)
    motion = network_motion(net)
    observations, _ = env.reset(seed=case)
    episodes = 0
    for _ in range(150):
        before = {"position": env._state.position.copy(), "seats": env._state.seats.copy()}
        actions = random_actions(observations["action_mask"], rng)
        observations, rewards, _, _, infos = env.step(actions)
        for copy in range(env.num_envs):
            for agent in range(env.config.n_shuttles):
                seen = {"observation": observations["observation"][copy, agent]}
                seen["action_mask"] = observations["action_mask"][copy, agent]
                assert env.single_observation_space.contains(seen)
            assert env.state_space.contains(env.state()[copy])
        ended = infos["ended"]
        if len(ended):  # a copy that ended reset itself: check the next step from its fresh state
            episodes += len(ended)
            for episode in infos["episode"]:
                metrics = episode["metrics"]
                assert metrics["served"] + metrics["unserved"] == metrics["requests"]
                assert 0 <= metrics["ride_time_violations"] <= metrics["served"]
                assert metrics["distance"] == sum(metrics["distance_per_shuttle"])
            continue
        _check_step(env, before, env._state.position, motion)
        load = (env._state.seats >= 0).sum(-1)
        team = -0.1 * (load.sum(-1) + env._state.n_waiting)[:, None]
        expected = (
            team
            if options["reward_sharing"] == "team"
            else -0.1 * (load + env._state.n_waiting[:, None] / load.shape[1])
        )
        assert np.allclose(rewards, expected)
    assert episodes >= 3  # every copy ended at least once (the time limit is 60)


def test_an_episode_is_counted_whole_and_its_trips_are_shortest_travel_times():
    """A fleet that serves everyone (greedy: its first listed drop-off, else its first listed pickup) ends
    terminated, every request served and measured by the network's travel times."""
    net = random_network(20, seed=5, longest=3)
    env = shuttle_v0.vector_env(task="fleet_n2", num_envs=2, network=net, max_cycles=2000, poisson_horizon=20)
    observations, _ = env.reset(seed=7)
    demand = [
        (env._state.origin[b, :k].copy(), env._state.destination[b, :k].copy())
        for b, k in enumerate(env._state.n_requests)
    ]
    ends = {}
    for _ in range(2000):
        masks = observations["action_mask"].astype(bool)
        actions = np.where(masks[..., 2:].any(-1), 2 + masks[..., 2:].argmax(-1), 0)
        observations, _, terminations, _, infos = env.step(actions)
        for copy, episode in zip(infos["ended"], infos["episode"]):
            ends.setdefault(int(copy), (episode, bool(terminations[copy, 0])))
        if len(ends) == 2:
            break
    for copy, (episode, terminated) in ends.items():
        metrics = episode["metrics"]
        origins, destinations = demand[copy]
        assert terminated and metrics["served"] == metrics["requests"] == len(origins)
        assert metrics["cumulative_trip_distance"] == int(net.travel_times[origins, destinations].sum())


def test_reset_seeds_copy_b_with_seed_plus_b_and_draws_trips_over_the_nodes():
    net = random_network(15, seed=0)
    env = shuttle_v0.vector_env(task="fleet_n4", num_envs=3, network=net)
    env.reset(seed=11)
    for b in range(3):
        rng = np.random.default_rng(11 + b)
        times = request_times(env.config, rng)
        origins, destinations = draw_trips(rng, len(times), net.num_nodes, 1)
        k = env._state.n_requests[b]
        assert k == len(times) and (env._state.origin[b, :k] == origins).all()
        assert (env._state.destination[b, :k] == destinations).all() and (origins != destinations).all()
    assert env.vehicle_nodes().tolist() == [[0, 3, 7, 11]] * 3  # vehicle i at node (i * V) // N
    assert env.network is net


def test_the_grid_as_a_network_has_manhattan_travel_times_and_the_core_drives_them():
    net = grid(6, 4)
    xy = net.coordinates
    manhattan = np.abs(xy[:, None, :] - xy[None, :, :]).sum(-1)
    assert (net.travel_times == manhattan).all()
    env = shuttle_v0.vector_env(task="fleet_n2", num_envs=1, network=net, start_nodes=[0, 23])
    observations, _ = env.reset(seed=0)
    home_eta = observations["observation"][0, :, 6] * network_motion(net).time_scale
    assert home_eta.tolist() == [0.0, 0.0]
    steps = 0
    env._state.home[:] = [23, 0]  # each vehicle's home action now drives to the other's corner
    env._observe(env._state)
    while env.vehicle_nodes()[0].tolist() != [23, 0]:
        observations, *_ = env.step(np.ones((1, 2), np.int64))
        steps += 1
    assert steps == 5 + 3 and env._state.distance[0].tolist() == [8, 8]


def test_hold_inside_an_edge_finishes_the_edge():
    net = ring()
    env = shuttle_v0.vector_env(task="fleet_n2", num_envs=1, network=net, start_nodes=[2, 3])
    env.reset(seed=0)
    env._state.home[:] = [0, 0]
    env._observe(env._state)  # the home action's target is node 0 now
    env.step(np.ones((1, 2), np.int64))  # both leave: 2 -> 3 (3 steps), 3 -> 0 (4 steps)
    nodes = []
    for _ in range(4):
        env.step(np.zeros((1, 2), np.int64))  # hold: finish the edge, then stay
        nodes.append(env.vehicle_nodes()[0].tolist())
    assert nodes == [[-1, -1], [3, -1], [3, 0], [3, 0]]


# -- refusals ------------------------------------------------------------------------------------------
def test_bad_networks_and_start_nodes_are_refused_in_one_line():
    net = random_network(5, seed=0)
    with refused("network must be a masp.networks.RoadNetwork, got 'dict'"):
        shuttle_v0.vector_env(task="fleet_n2", network={"nodes": 5})
    with refused("start_nodes[1] must be a node id in [0, 4] (the network has 5 nodes), got 5"):
        shuttle_v0.vector_env(task="fleet_n2", network=net, start_nodes=[0, 5])
    with refused("start_nodes must be one node per vehicle (2), got [3]"):
        shuttle_v0.vector_env(task="fleet_n2", network=net, start_nodes=[0, 1, 2])
    with refused("start_nodes needs a network (on the grid, start_cells places the vehicles)"):
        shuttle_v0.vector_env(task="fleet_n2", start_nodes=[0, 1])
    with refused(
        "on a road network grid_size, start_cells do not apply (the network holds the places, start_nodes "
        "places the vehicles): leave them out"
    ):
        shuttle_v0.vector_env(task="fleet_n2", network=net, grid_size=5, start_cells=[(0, 0), (1, 1)])
    with refused("the array fleet core does not cover reward='paper' (it needs 'service')"):
        shuttle_v0.vector_env(task="fleet_n2", network=net, reward="paper")


# -- what a vehicle sees, by hand --------------------------------------------------------------------------
def test_the_observation_of_two_vehicles_on_a_ring_by_hand():
    """The ring's box is the unit square and its longest travel time 9 (from node 1 to node 0). Vehicle 0 at
    node 0, vehicle 1 at node 2; request 0 from node 1 to node 3, request 1 from node 3 to node 0."""
    options = {"capacity": 2, "max_waiting_observed": 2, "max_onboard_observed": 1, "poisson_rate": 0.0}
    env = shuttle_v0.vector_env(task="fleet_n2", num_envs=1, network=ring(), start_nodes=[0, 2], **options)
    env.reset(seed=0)
    state = env._state
    state.origin[0, :2], state.destination[0, :2] = [1, 3], [3, 0]
    seen = env._observe(state)["observation"][0] * 9  # ETAs and travel times in steps
    assert (seen[:, :7] / 9).tolist() == [[-1, -1, 0, 1, 0, 0, 0], [1, 1, 0, 1, 0, 0, 0]]
    # own 7 | onboard 5 (none) | waiting 8 x 2: present, offset (2), ETA, trip offset (2), trip time, wait | other
    assert seen[0, 7:12].tolist() == [0] * 5
    assert seen[0, 12:20].tolist() == [9, 9, 0, 1, -9, 9, 5, 0]  # request 0 first: 1 step away
    assert seen[0, 20:28].tolist() == [9, 0, 9, 6, 0, -9, 4, 0]  # request 1: 6 steps away, a 4-step trip
    assert seen[1, 12:20].tolist() == [9, -9, 0, 3, 0, -9, 4, 0]  # from node 2 request 1 is 3 steps away
    assert seen[0, 28:].tolist() == [9, 9, 3, 0] and seen[1, 28:].tolist() == [-9, -9, 7, 0]
    # state(): time | per vehicle x, y, steps left, at a node, load | the oldest waiting: present, origin x, y,
    # destination x, y, wait | per vehicle its rider: present, destination x, y, ride
    vehicles, waiting = [-1, -1, 0, 1, 0, 1, 1, 0, 1, 0], [1, 1, -1, -1, 1, 0, 1, -1, 1, -1, -1, 0]
    assert env.state()[0].tolist() == [0, *vehicles, *waiting, *[0] * 8]
    pickup_first = 2 + 1 + 0  # hold, home, one drop-off slot, then the pickups
    env.step(np.array([[pickup_first, 0]]))  # vehicle 0 drives to node 1 (one step) and boards request 0
    seen = env._observe(state)["observation"][0]
    assert seen[0, 7:12].tolist() == [1, -1, 1, pytest.approx(5 / 9), 0]  # its drop-off at node 3, 5 steps on
    after = env.state()[0]
    assert after[11:23].tolist() == [1, -1, 1, -1, -1, pytest.approx(1 / 200), *[0] * 6]  # request 1 waits on
    assert after[23:31].tolist() == [1, -1, 1, 0, 0, 0, 0, 0]  # vehicle 0 carries request 0 to node 3
    env.step(np.array([[2, 0]]))  # toward the drop-off: one step into the edge 1 -> 2 of 2 steps
    seen = env._observe(state)["observation"][0]
    assert seen[0, :7].tolist() == [1, 0, pytest.approx(1 / 9), 0, 0.5, pytest.approx(2 / 200), pytest.approx(8 / 9)]
    assert env.vehicle_nodes().tolist() == [[-1, 2]]


def test_every_entry_of_the_observation_is_written(monkeypatch):
    """The observation is allocated unfilled: filled with NaN first, nothing of it may show."""
    net = random_network(12, seed=4, longest=4)
    env = shuttle_v0.vector_env(task="fleet_n4", num_envs=2, network=net, capacity=2)

    class NanFilled:  # numpy, but what np.empty gives is NaN throughout
        def __getattr__(self, name):
            return getattr(np, name)

        def empty(self, shape, dtype=float):
            return np.full(shape, np.nan, dtype)

    monkeypatch.setattr(network_observation, "np", NanFilled())
    observations, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        observations, *_ = env.step(random_actions(observations["action_mask"], rng))
        assert not np.isnan(observations["observation"]).any()


def test_the_thousand_vehicle_task_keeps_its_fleet_and_demand_on_any_network():
    env = shuttle_v0.vector_env(task="fleet_n1000", network=grid(8, 8))
    config = env.config
    assert config.n_shuttles == 1000 and config.initial_requests == 1000
    assert config.initial_requests + config.poisson_rate * config.poisson_horizon == 5000  # 0.04 a vehicle a step
    observations, _ = env.reset(seed=0)
    assert env.others_observed == 16  # its 16 nearest others, not all 999
    assert observations["observation"].shape == (1, 1000, 7 + 5 * 4 + 8 * 6 + 4 * 16)
    observations, *_ = env.step(random_actions(observations["action_mask"], np.random.default_rng(0)))
    assert env.single_observation_space["observation"].contains(observations["observation"][0, 0])


@pytest.mark.slow
def test_the_thousand_vehicle_task_drives_on_the_64_by_64_grid():
    env = shuttle_v0.vector_env(task="fleet_n1000")
    assert repr(env.network) == "GridNetwork(64 x 64)"
    observations, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        observations, *_ = env.step(random_actions(observations["action_mask"], rng))
    assert (env._state.distance > 0).any()


def test_the_others_come_in_a_fixed_order_relative_to_each_observer():
    rolled = network_observation._rolled(np.array([[10, 11, 12, 13], [20, 21, 22, 23]]))
    assert rolled[0].tolist() == [[11, 12, 13], [12, 13, 10], [13, 10, 11], [10, 11, 12]]
    assert rolled[1, 3].tolist() == [20, 21, 22]


def test_bad_options_are_refused_before_the_network_tables_are_made():
    big = random_network(17_000, seed=0, chords=0)  # its all-pairs tables would pass masp's memory limit
    with refused("start_nodes[0] must be a node id in [0, 16999] (the network has 17000 nodes), got -1"):
        shuttle_v0.vector_env(task="fleet_n2", network=big, start_nodes=[-1, 0])
    with refused("others_observed must be None or an integer in [1, 1], got 2"):
        shuttle_v0.vector_env(task="fleet_n2", network=big, others_observed=2)
    with pytest.raises(ValueError, match=r"^nodes=17000: the network.s all-pairs travel times and next hops would"):
        shuttle_v0.vector_env(task="fleet_n2", network=big)


def test_the_others_travel_times_come_skewed_in_the_same_order():
    matrix = np.arange(16).reshape(1, 4, 4)  # matrix[0, i, j] = 4 i + j
    skewed = network_observation._skewed(matrix)
    assert skewed[0].tolist() == [[1, 2, 3], [6, 7, 4], [11, 8, 9], [12, 13, 14]]


def test_one_copy_sees_what_the_same_copy_sees_among_several():
    """One copy gathers its travel times row by row, several by pairs: the same numbers."""
    net = random_network(30, seed=6, longest=4)
    alone = shuttle_v0.vector_env(task="fleet_n4", num_envs=1, network=net)
    among = shuttle_v0.vector_env(task="fleet_n4", num_envs=2, network=net)
    seen_alone, _ = alone.reset(seed=1)  # copy 1 of a reset(seed=0) plays seed 1
    seen_among, _ = among.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(60):
        assert (seen_alone["observation"][0] == seen_among["observation"][1]).all()
        assert (alone.state()[0] == among.state()[1]).all()
        actions = random_actions(seen_among["action_mask"], rng)
        seen_alone, *_ = alone.step(actions[1:])
        seen_among, *_ = among.step(actions)


# -- others_observed: the nearest other vehicles -----------------------------------------------------------
def test_the_nearest_others_on_a_ring_by_hand():
    """The ring's travel times: from node 0 to 1, 2, 3: 1, 3, 6; from 1: 2, 5, 9 (to 2, 3, 0); from 2: 3, 7, 8
    (to 3, 0, 1). Four vehicles, the two nearest others observed: ties go to the lower vehicle index."""
    options = {"capacity": 2, "max_waiting_observed": 1, "max_onboard_observed": 1, "poisson_rate": 0.0}
    env = shuttle_v0.vector_env(task="fleet_n4", network=ring(), start_nodes=[0, 2, 1, 2], others_observed=2, **options)
    env.reset(seed=0)
    state = env._state
    assert env.single_observation_space["observation"].shape == (7 + 5 + 8 + 4 * 2,)
    views = network_observation.NetworkViews(state, env.config, env._motion)
    others, eta = network_observation.nearest_others(views, 2)
    assert others[0].tolist() == [[2, 1], [3, 0], [1, 3], [1, 0]]  # vehicle 0: 2 at 1 step, then 1 and 3 tie at 3
    assert eta[0].tolist() == [[1, 3], [0, 7], [2, 2], [0, 7]]
    state.seats[0, 1, 0] = 0  # vehicle 1 carries one rider (load 1 / 2)
    seen = env._observe(state)["observation"][0, :, 20:] * 9  # x offsets (2), y offsets (2), ETAs (2), loads (2)
    assert seen[0].tolist() == [9, 9, 0, 9, 1, 3, 0, 4.5]  # to node 1 (1, 0), then node 2 (1, 1)
    assert seen[1].tolist() == [0, -9, 0, -9, 0, 7, 0, 0]  # vehicle 3 at its own node, then vehicle 0
    assert seen[2].tolist() == [0, 0, 9, 9, 2, 2, 4.5, 0]  # from node 1 (1, 0) both at node 2 (1, 1)
    state.position[0, 2] = 4  # vehicle 2 inside the edge 1 -> 2, one step from node 2
    others, eta = network_observation.nearest_others(
        network_observation.NetworkViews(state, env.config, env._motion), 2
    )
    assert others[0].tolist() == [[1, 2], [2, 3], [1, 3], [1, 2]]  # from vehicle 0 all three tie at 3 steps
    assert eta[0].tolist() == [[3, 3], [0, 0], [1, 1], [0, 0]]  # vehicle 2 counts its step left
    assert env._observe(state)["observation"][0, 2, 24:26].tolist() == [pytest.approx(1 / 9)] * 2


def test_others_observed_is_refused_out_of_its_bounds_and_on_the_grid():
    net = random_network(6, seed=0)
    for bad in (0, 4, 2.0, "2"):
        with refused(f"others_observed must be None or an integer in [1, 3], got {bad!r}"):
            shuttle_v0.vector_env(task="fleet_n4", network=net, others_observed=bad)
    with refused("others_observed must be None with a single vehicle (there are no others), got 1"):
        shuttle_v0.vector_env(task="fleet_n4", network=net, n_shuttles=1, others_observed=1)
    with refused("others_observed needs a network (the grid core observes every other vehicle)"):
        shuttle_v0.vector_env(task="fleet_n4", others_observed=2)
    with refused("unknown shuttle env option(s): others_observed"):  # the per-object env keeps its layout
        shuttle_v0.parallel_env(task="fleet_n4", others_observed=2)


def _nearest_by_hand(env, copy: int) -> tuple[list, list]:
    """Each vehicle's others and waiting requests ranked one by one: (ETA, vehicle) and (ETA, column)."""
    state, motion, n = env._state, env._motion, env.config.n_shuttles
    position = state.position[copy]
    reaches, steps_left = motion.reaches[position], motion.steps_left[position]
    v, waiting = motion.num_nodes, state.waiting[copy, : state.n_waiting[copy]]
    others, listed = [], []
    for i in range(n):
        eta = [int(steps_left[i] + motion.travel[reaches[i] * v + reaches[j]]) for j in range(n)]
        others.append(sorted((eta[j], j) for j in range(n) if j != i)[: env.others_observed])
        origins = state.origin[copy, waiting]
        ranked = sorted((int(motion.travel[reaches[i] * v + o]), w) for w, o in enumerate(origins))
        listed.append([int(waiting[w]) for _, w in ranked[: env.config.max_waiting_observed]])
    return others, listed


@pytest.mark.parametrize("case", range(6))
def test_the_nearest_others_and_waiting_listings_match_a_ranking_by_hand_on_random_networks(case, monkeypatch):
    """At B = 1 from the items at the nearest nodes (here at any size; 2 or 5 nodes read first: many rows
    ranked in full), at B = 2 by ranking every key."""
    monkeypatch.setattr(network_observation, "NEAR_FIRST_KEYS", 0)
    monkeypatch.setattr(network_motion_module, "NEAREST_NODES", (2, 5, 256)[case // 2])
    rng = np.random.default_rng(100 + case)
    net = random_network(int(rng.integers(3, 40)), seed=case, longest=int(rng.integers(1, 5)))
    n = int(rng.integers(2, 12))
    k = int(rng.integers(1, n))
    options = {"n_shuttles": n, "max_waiting_observed": int(rng.integers(1, 4)), "poisson_rate": 1.0}
    env = shuttle_v0.vector_env(task="fleet_n4", num_envs=(1, 2)[case % 2], network=net, others_observed=k, **options)
    observations, _ = env.reset(seed=case)
    for _ in range(25):
        for copy in range(env.num_envs):
            others, listed = _nearest_by_hand(env, copy)
            views = network_observation.NetworkViews(env._state, env.config, env._motion)
            chosen, eta = network_observation.nearest_others(views, k)
            assert [list(zip(e, o)) for e, o in zip(eta[copy].tolist(), chosen[copy].tolist())] == others
            requests, present = views.listed_requests(env._state)
            assert [r[p].tolist() for r, p in zip(requests[copy], present[copy])] == listed
            for agent in range(n):
                seen = {"observation": observations["observation"][copy, agent]}
                seen["action_mask"] = observations["action_mask"][copy, agent]
                assert env.single_observation_space.contains(seen)
        observations, *_ = env.step(random_actions(observations["action_mask"], rng))


@pytest.mark.parametrize("nearest_nodes", [1, 2, 4, 256])
def test_the_items_at_the_nearest_nodes_rank_as_every_key_does(nearest_nodes, monkeypatch):
    """_nearest_items against the smallest keys of the full ranking, with observers among the items or not,
    on grids (many ties) and random networks, whatever the nodes read first."""
    monkeypatch.setattr(network_motion_module, "NEAREST_NODES", nearest_nodes)
    rng = np.random.default_rng(nearest_nodes)
    for case in range(40):
        net = grid(int(rng.integers(2, 9)), int(rng.integers(2, 9))) if case % 2 else random_network(30, seed=case)
        motion = network_motion(net)
        mine = case % 4 < 2
        at = rng.integers(0, net.num_nodes, int(rng.integers(2, 25)))
        items = at if mine else rng.integers(0, net.num_nodes, int(rng.integers(1, 30)))
        k = int(rng.integers(1, len(items))) if mine else int(rng.integers(1, 8))
        keys = np.take(motion.travel, at[:, None] * net.num_nodes + items).astype(np.int64) * len(items)
        keys += np.arange(len(items))
        if mine:
            keys[np.arange(len(at)), np.arange(len(at))] = np.iinfo(np.int64).max
        expected = np.sort(keys, axis=-1)[:, :k]
        if expected.shape[1] < k:
            expected = np.pad(expected, ((0, 0), (0, k - expected.shape[1])), constant_values=np.iinfo(np.int64).max)
        assert (network_observation._nearest_items(motion, at, items, k, mine) == expected).all()
