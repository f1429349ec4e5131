"""The PettingZoo face of the array core on a road network (``parallel_env(network=...)``): the API PettingZoo
checks, the same play as the batched face, a world of ``NetworkVehicle``s that matches the arrays, and the
planners routing by road through it, every request counted."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from masp.algos.planners.registry import make_planner
from masp.core.episode import play_episode
from masp.envs import shuttle_v0
from masp.envs.shuttle.tasks import TASKS
from masp.envs.shuttle.types import NetworkVehicle
from masp.eval.methods import MethodSpec
from masp.networks import NetworkTravel, random_network

NETWORK = random_network(40, seed=3)
OPTIONS = {"task": "fleet_n4", "network": NETWORK, "max_cycles": 120, "poisson_horizon": 60}


def face(**options):
    return shuttle_v0.parallel_env(**{**OPTIONS, **options})


def random_actions(observations: dict, rng: np.random.Generator) -> dict:
    return {a: int(rng.choice(np.flatnonzero(o["action_mask"]))) for a, o in observations.items()}


def test_a_network_takes_the_core_and_the_per_object_env_refuses_it_in_one_line():
    assert type(face()).__name__ == "FleetParallelEnv"
    assert type(shuttle_v0.parallel_env(task="fleet_n4")).__name__ == "ShuttleParallelEnv"
    with pytest.raises(ValueError, match="backend='objects' drives the grid only"):
        face(backend="objects")


def test_the_network_face_passes_pettingzoos_parallel_api_test():
    parallel_api_test(face(), num_cycles=200)


def test_the_face_plays_what_the_batched_face_plays_on_the_same_seed_and_actions():
    env, batch = face(), shuttle_v0.vector_env(num_envs=1, **OPTIONS)
    observations, _ = env.reset(seed=11)
    arrays, _ = batch.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(OPTIONS["max_cycles"]):
        for i, agent in enumerate(env.possible_agents):
            np.testing.assert_array_equal(observations[agent]["observation"], arrays["observation"][0, i])
            np.testing.assert_array_equal(observations[agent]["action_mask"], arrays["action_mask"][0, i])
        np.testing.assert_array_equal(env.state(), batch.state()[0])
        actions = random_actions(observations, rng)
        observations, rewards, terminations, truncations, infos = env.step(actions)
        arrays, batch_rewards, *_, batch_infos = batch.step(np.array([list(actions.values())]))
        assert list(rewards.values()) == batch_rewards[0].tolist()
        if any(terminations.values()) or any(truncations.values()):
            break
    episode = infos["shuttle_0"]["episode"]
    assert episode["metrics"] == batch_infos["episode"][0]["metrics"]
    assert len(episode["passengers"]) == episode["metrics"]["released"]
    trips = [p["trip_distance"] for p in episode["passengers"] if p["status"] == "served"]
    assert sum(trips) == episode["metrics"]["cumulative_trip_distance"]
    travel = NetworkTravel(NETWORK)
    assert all(p["trip_distance"] == travel.time(p["origin"], p["destination"]) for p in episode["passengers"])


def test_the_world_names_nodes_and_the_steps_left_as_the_arrays_hold_them():
    env = face()
    observations, _ = env.reset(seed=5)
    rng = np.random.default_rng(1)
    motion = env._core._motion
    for _ in range(40):
        world = env.world
        assert isinstance(world.travel, NetworkTravel) and world.travel.network is NETWORK
        positions = env._core._state.position[0]
        for vehicle, position in zip(world.shuttles, positions):
            assert isinstance(vehicle, NetworkVehicle)
            assert (vehicle.cell, vehicle.steps_left) == (motion.reaches[position], motion.steps_left[position])
        for agent, vehicle in zip(env.possible_agents, world.shuttles):
            listed = env.stop_targets(agent)
            assert listed[0] == vehicle.cell and all(p is None or 0 <= p < NETWORK.num_nodes for p in listed)
        assert all(isinstance(p.origin, int) for p in world.waiting)
        observations, *_ = env.step(random_actions(observations, rng))


@pytest.mark.parametrize("planner", ["nearest", "wait_aware", "dispatch", "reinsert_6", "rolling_ortools"])
def test_the_planners_play_whole_episodes_on_a_road_network_and_serve_better_than_chance(planner):
    if planner == "rolling_ortools":
        pytest.importorskip("ortools")
    options = {"lns_iterations": 0} if planner == "rolling_ortools" else {}
    metrics = {}
    for name, kwargs in ((planner, options), ("random", {})):
        env = face(max_cycles=400)
        metrics[name] = play_episode(env, make_planner(name, **kwargs), seed=2).report["metrics"]
    served = metrics[planner]
    assert served["served"] == served["requests"]  # 400 steps are time enough to serve all 60 steps' requests
    assert served["served"] + served["unserved"] == served["requests"]
    assert served["mean_service"] < metrics["random"]["mean_service"]


def test_the_lookahead_planners_refuse_the_network_face():
    env = face()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="steers by the grid's headings"):
        make_planner("lookahead_insert").reset(env)


def test_the_evaluator_scores_planners_and_an_offline_solver_on_a_road_network_task():
    pytest.importorskip("ortools")
    from masp.eval.runner import episodes_from_seeds, evaluate

    methods = ["nearest", "dispatch", MethodSpec("offline_darp", {"lns_iterations": 0})]
    rows = evaluate(methods, {"task": "network_n8"}, episodes_from_seeds(1, 100_000), progress=False)
    assert [row["method"] for row in rows] == ["nearest", "dispatch", "offline_darp"]
    for row in rows:
        assert row["served"] + row["unserved"] == row["requests"] > 0, row["method"]
    # Every method faced the same demand, and the trips are timed by road (the same sum for all).
    assert len({(row["requests"], row["cumulative_trip_distance"]) for row in rows}) == 1
    network, env = TASKS["network_n8"].network(), shuttle_v0.parallel_env(task="network_n8")
    env.reset(seed=100_000)
    trips = sum(NetworkTravel(network).time(p.origin, p.destination) for p in env.world.passengers)
    assert rows[-1]["cumulative_trip_distance"] == trips


def test_an_action_with_no_stop_holds_and_the_world_names_where_the_vehicle_goes():
    env = face()
    observations, _ = env.reset(seed=4)
    motion, state = env._core._motion, env._core._state
    for _ in range(60):  # drive with allowed stops until some vehicle is inside an edge
        masks = {a: o["action_mask"] for a, o in observations.items()}
        inside = [i for i, p in enumerate(state.position[0]) if motion.node_at[p] < 0]
        if inside:
            break
        observations, *_ = env.step({a: int(np.flatnonzero(m)[-1]) for a, m in masks.items()})
    assert inside, "no vehicle entered a longer edge in 60 steps"
    vehicle = inside[0]
    empty = {
        a: int(np.flatnonzero(o["action_mask"] == 0)[0]) if (o["action_mask"] == 0).any() else 0
        for a, o in observations.items()
    }
    ahead = int(motion.reaches[state.position[0, vehicle]])
    env.step(empty)
    assert env.world.shuttles[vehicle].target == ahead  # held: on to the node its edge reaches
