"""Passenger time windows (``max_wait``) in the array core, and the transport metrics ``empty_distance`` and
``mean_detour`` in both envs: the core (both faces) plays the per-object env's episodes step for step with
``max_wait`` set and requests really abandoned; on a road network no abandoned request ever boards and every
request is accounted for once; the metrics on hand-worked episodes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_fleet_parallel import assert_same_views, same

from masp.envs import shuttle_v0
from masp.envs.fleet import dynamics
from masp.envs.fleet.compare import choose, play_both
from masp.envs.fleet.parallel import FleetParallelEnv
from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.networks import random_network

WINDOWS = {"task": "fleet_n4", "max_wait": 8}
FORWARD, STAY = 0, 3  # the turn actions (masp/envs/shuttle/dynamics.py)


# -- the core plays max_wait as the per-object env ----------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_vector_core_plays_max_wait_as_the_per_object_env_and_requests_are_abandoned(seed):
    """Observations, masks, state(), rewards, dones, returns and metrics equal at every step (``play_both``), on
    episodes that end at the time limit (random stops) and served, with nobody left waiting (greedier stops)."""
    played = play_both("fleet_n4", copies=3, seed=seed, episodes=2, greedy=(0.0, 0.5, 0.9)[seed], max_wait=8)
    assert played.episodes == 6 and played.abandoned > 0
    assert played.terminated == (0, 6, 6)[seed]


def test_a_window_of_one_step_plays_as_the_per_object_env():
    """The tightest window: a request not picked up in the step after it is made leaves."""
    played = play_both("fleet_n2", copies=2, seed=4, episodes=2, greedy=0.9, max_wait=1, grid_size=4, start_cells=None)
    assert played.abandoned > 0


def _play_faces(options: dict, seed: int, episodes: int, greedy: float) -> list[dict]:
    """The core's PettingZoo face and the per-object env side by side (every output and the world compared,
    the vehicles' empty distances too); each episode's metrics."""
    core, objects = FleetParallelEnv(**options), ShuttleParallelEnv(**options)
    agents, rng, metrics = objects.possible_agents, np.random.default_rng(seed), []
    for episode in range(episodes):
        outputs = (core.reset(seed=seed), objects.reset(seed=seed)) if episode == 0 else (core.reset(), objects.reset())
        assert same(*outputs)
        while objects.agents:
            assert_same_views(core, objects, f"in episode {episode}")
            empty = [[s.empty_distance for s in env.world.shuttles] for env in (core, objects)]
            assert empty[0] == empty[1]
            masks = np.stack([core.action_masks()[a] for a in agents])[None]
            actions = dict(zip(agents, choose(masks, rng, greedy)[0].tolist()))
            outputs = core.step(actions), objects.step(actions)
            assert same(*outputs)
        assert_same_views(core, objects, f"after episode {episode}")
        metrics.append(outputs[1][4][agents[0]]["episode"]["metrics"])
    return metrics


def test_the_parallel_face_plays_max_wait_as_the_per_object_env_world_included():
    metrics = [m for seed in (0, 1) for m in _play_faces(WINDOWS, seed, 2, 0.5)]
    assert sum(m["abandoned"] for m in metrics) > 0
    abandoned = [m for m in metrics if m["abandoned"]]
    assert all(m["unserved"] >= m["abandoned"] for m in abandoned)


def test_without_max_wait_the_step_never_looks_for_abandoned_requests(monkeypatch):
    def refuse(*args):
        raise AssertionError("abandon called without max_wait")

    monkeypatch.setattr(dynamics, "abandon", refuse)
    assert play_both("fleet_n4", copies=2, seed=0, episodes=1, greedy=0.5).abandoned == 0


# -- on a road network -----------------------------------------------------------------------------------
@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**31), max_wait=st.integers(1, 12), n=st.integers(1, 4), rate=st.floats(0.2, 2.0))
def test_on_a_network_no_abandoned_request_boards_and_every_request_is_counted_once(seed, max_wait, n, rate):
    network = random_network(12, seed % 1000)
    options = {"n_shuttles": n, "capacity": 2, "poisson_rate": rate, "poisson_horizon": 15, "max_cycles": 30}
    env = shuttle_v0.vector_env(task="fleet_n4", num_envs=3, network=network, max_wait=max_wait, **options)
    observations, _ = env.reset(seed=seed)
    state, rng = env._state, np.random.default_rng(seed)
    gone: list[set[int]] = [set() for _ in range(3)]  # each copy's abandoned requests this episode
    episodes = 0
    for _ in range(70):
        waiting_before = [set(state.waiting[b, : state.n_waiting[b]].tolist()) for b in range(3)]
        seated_before = [set(state.seats[b][state.seats[b] >= 0].tolist()) for b in range(3)]
        abandoned_before = state.abandoned.copy()
        observations, _, _, _, infos = env.step(choose(observations["action_mask"], rng, 0.5))
        for episode in infos["episode"]:
            m = episode["metrics"]
            still = m["released"] - m["served"] - m["abandoned"]  # waiting or on board at the end
            assert m["abandoned"] + m["served"] + still + m["unreleased"] == m["requests"] and still >= 0
            assert 0 <= m["empty_distance"] <= m["distance"]
            episodes += 1
        for b in set(range(3)) - set(infos["ended"].tolist()):
            waiting = state.waiting[b, : state.n_waiting[b]]
            seated = set(state.seats[b][state.seats[b] >= 0].tolist())
            boarded = seated - seated_before[b]
            left = waiting_before[b] - set(waiting.tolist()) - boarded
            assert not boarded & gone[b]  # an abandoned request never boards later
            assert state.abandoned[b] - abandoned_before[b] == len(left)
            t = state.t[b]
            assert all(t - state.request_time[b, p] >= max_wait for p in left)
            assert np.all(t - state.request_time[b, waiting] < max_wait)  # those that stay are within their window
            gone[b] |= left
            unreleased = state.n_requests[b] - state.released[b]
            live = len(waiting) + len(seated)
            assert state.abandoned[b] + state.served[b] + live + unreleased == state.n_requests[b]
        for b in infos["ended"].tolist():
            gone[b] = set()
    assert episodes > 0


def test_on_a_network_requests_are_abandoned_and_the_metrics_add_up():
    network = random_network(20, 3)
    env = shuttle_v0.vector_env(
        task="fleet_n4", num_envs=4, network=network, n_shuttles=2, poisson_rate=1.5, max_wait=4
    )
    observations, _ = env.reset(seed=0)
    rng, metrics = np.random.default_rng(0), []
    while len(metrics) < 4:
        observations, _, _, _, infos = env.step(choose(observations["action_mask"], rng, 0.5))
        metrics += [e["metrics"] for e in infos["episode"]]
    assert all(m["abandoned"] > 0 for m in metrics)
    assert all(m["empty_distance"] == sum(m["empty_distance_per_shuttle"]) for m in metrics)


# -- empty_distance and mean_detour ------------------------------------------------------------------------
def _one_shuttle(scenario: list[dict], **options) -> ShuttleParallelEnv:
    """One shuttle at (0, 0) facing east on a 5 x 2 grid, turn actions and a stay, no guidance, ``scenario``'s
    requests."""
    return ShuttleParallelEnv(
        **options,
        n_shuttles=1,
        grid_size=(5, 2),
        start_cells=[(0, 0)],
        start_headings=["east"],
        guidance="off",
        stay_action=True,
        observation="full",
        reward="service",
        demand="scenario",
        scenario=scenario,
    )


def _play(env: ShuttleParallelEnv, actions: list[int]) -> dict:
    env.reset(seed=0)
    for action in actions:
        *_, infos = env.step({"shuttle_0": action})
    assert not env.agents  # the episode ended with the last action
    return infos["shuttle_0"]["episode"]["metrics"]


def test_empty_distance_counts_the_steps_begun_with_nobody_onboard():
    """Forward three times: (1, 0) empty, (2, 0) empty (boarding there comes after the move), (3, 0) with the
    passenger, who alights there: 3 cells driven, 2 of them empty."""
    env = _one_shuttle([{"origin": [2, 0], "destination": [3, 0], "request_time": 0}])
    m = _play(env, [FORWARD] * 3)
    assert (m["distance"], m["empty_distance"], m["empty_distance_per_shuttle"]) == (3, 2, [2])
    assert env.world.shuttles[0].empty_distance == 2


def test_mean_detour_is_the_mean_ride_over_the_shortest_trip_time():
    """The first passenger rides 1 -> 2 in two steps (a stay on the way): detour 2; the second 2 -> 4 in two
    steps, the shortest way: detour 1. Their mean is 1.5; the shuttle drove 4 cells, 1 of them empty."""
    scenario = [
        {"origin": [1, 0], "destination": [2, 0], "request_time": 0},
        {"origin": [2, 0], "destination": [4, 0], "request_time": 2},
    ]
    m = _play(_one_shuttle(scenario), [FORWARD, STAY, FORWARD, FORWARD, FORWARD])
    assert m["served"] == 2 and m["mean_in_vehicle"] == 2.0
    assert m["mean_detour"] == 1.5
    assert (m["distance"], m["empty_distance"]) == (4, 1)


def test_mean_detour_is_nan_with_nobody_served_in_both_envs():
    scenario = [{"origin": [4, 1], "destination": [0, 0], "request_time": 0}]
    assert math.isnan(_play(_one_shuttle(scenario, max_cycles=2), [FORWARD, FORWARD])["mean_detour"])
    vec = shuttle_v0.vector_env(task="fleet_n4", num_envs=1, initial_requests=0, poisson_rate=1e-9, max_cycles=3)
    vec.reset(seed=0)
    for _ in range(3):
        _, _, _, _, infos = vec.step(np.ones((1, 4), np.int64))  # every vehicle drives home
    m = infos["episode"][0]["metrics"]
    assert m["served"] == 0 and math.isnan(m["mean_detour"])


def test_in_the_core_a_step_counts_as_empty_when_its_vehicle_began_it_with_nobody_on_board():
    vec = shuttle_v0.vector_env(task="fleet_n4", num_envs=4, max_wait=12)
    observations, _ = vec.reset(seed=1)
    state, rng = vec._state, np.random.default_rng(1)
    empty_steps = loaded_steps = 0
    for _ in range(60):
        began_empty = (state.seats < 0).all(-1)
        distance, empty = state.distance.copy(), state.empty_distance.copy()
        observations, _, _, _, infos = vec.step(choose(observations["action_mask"], rng, 0.9))
        on = ~np.isin(np.arange(4), infos["ended"])  # the copies that did not restart
        moved = (state.distance - distance)[on]
        assert np.array_equal((state.empty_distance - empty)[on], moved * began_empty[on])
        empty_steps += (moved * began_empty[on]).sum()
        loaded_steps += (moved * ~began_empty[on]).sum()
    assert empty_steps > 0 and loaded_steps > 0


def test_the_core_adds_the_detours_of_one_vehicle_in_boarding_order_not_seat_order():
    """Three riders who boarded together in request order 0, 1, 2 sit in seats 2, 0, 1 and alight at once, with
    detours 1, 1 and 1/3: the float sum is the per-object env's, (1 + 1) + 1/3, which differs in its last bit
    from the seat order's (1/3 + 1) + 1."""
    vec = shuttle_v0.vector_env(task="fleet_n2", num_envs=1, capacity=3, grid_size=10, start_cells=[(2, 5), (0, 0)])
    vec.reset(seed=0)
    state, w = vec._state, vec.config.width
    here = 2 + w * 5
    state.t[0], state.n_waiting[0], state.waiting[0] = 10, 0, -1  # nobody waiting: the step only drops off
    state.origin[0, :3] = [3 + w * 5, 2 + w * 4, 5 + w * 5]  # trips of 1, 1 and 3 cells to (2, 5)
    state.destination[0, :3], state.request_time[0, :3], state.pickup_time[0, :3] = here, 0, 9  # rides of 1
    state.seats[0, 0], state.seats[0, 1] = [2, 0, 1], -1
    dynamics.serve(state, vec.config)
    assert state.served[0] == 3 and (state.seats[0] < 0).all()
    assert state.detours[0] == (1.0 + 1.0) + 1 / 3 != (1 / 3 + 1.0) + 1.0


def test_on_a_network_the_parallel_face_reports_what_the_vector_face_reports_abandoned_requests_included():
    """The face's report is built from its world (the per-object env's metrics over the mirror's records); it
    equals the core's own tallies, and names the abandoned requests."""
    options = {"task": "fleet_n4", "network": random_network(15, 2), "n_shuttles": 2, "max_wait": 5}
    face, vec = FleetParallelEnv(**options), shuttle_v0.vector_env(num_envs=1, **options)
    observations, _ = face.reset(seed=9)
    vec.reset(seed=9)
    rng, agents = np.random.default_rng(9), face.possible_agents
    while face.agents:
        masks = np.stack([observations[a]["action_mask"] for a in agents])[None]
        actions = choose(masks, rng, 0.5)
        observations, _, _, _, infos = face.step(dict(zip(agents, actions[0].tolist())))
        _, _, _, _, vec_infos = vec.step(actions)
    report = infos[agents[0]]["episode"]
    assert same(report["metrics"], vec_infos["episode"][0]["metrics"])
    statuses = [p["status"] for p in report["passengers"]]
    assert statuses.count("abandoned") == report["metrics"]["abandoned"] > 0
    assert all(p["pickup_time"] is None for p in report["passengers"] if p["status"] == "abandoned")
