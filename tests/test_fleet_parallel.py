"""The PettingZoo face of the array core (``FleetParallelEnv``, ``parallel_env(backend="core")``) against the
per-object env: PettingZoo's API test; whole episodes on every fleet task and the corrected task with stop
actions, every output compared (observations, masks, rewards and their types, terminations, truncations, infos
with the report, ``state()``, ``action_masks()``, ``stop_targets()``, the world the planners read); resets
without a seed; the planners acting the same on both; bad input refused with the per-object env's messages."""

from __future__ import annotations

import doctest
import functools
import math
import types

import numpy as np
import pytest
from pettingzoo.test import max_cycles_test, parallel_api_test, parallel_seed_test
from pettingzoo.test.state_test import test_state as state_test

from masp.algos.planners.registry import PLANNER_ENV, make_planner
from masp.core.episode import play_episode
from masp.envs import shuttle_v0
from masp.envs.fleet import parallel
from masp.envs.fleet.compare import choose
from masp.envs.fleet.parallel import FleetParallelEnv
from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.envs.shuttle.tasks import TASKS, on_network

FLEET_TASKS = tuple(name for name in TASKS if name.startswith("fleet_") and not on_network(name))
COVERED = [{"task": task} for task in FLEET_TASKS] + [{"task": "corrected", "action_mode": "stop"}]


def same(ours, theirs) -> bool:
    """Equal value for value and type for type, through dicts, lists and tuples; arrays of the same dtype,
    shape and values; a NaN equals a NaN."""
    if type(ours) is not type(theirs):
        return False
    if isinstance(ours, dict):
        return ours.keys() == theirs.keys() and all(same(ours[k], theirs[k]) for k in ours)
    if isinstance(ours, list | tuple):
        return len(ours) == len(theirs) and all(map(same, ours, theirs))
    if isinstance(ours, np.ndarray):
        return ours.dtype == theirs.dtype and np.array_equal(ours, theirs)
    if isinstance(ours, float) and math.isnan(ours):
        return math.isnan(theirs)
    return ours == theirs


def world_record(world) -> tuple:
    """Everything a planner reads of the world, as plain values."""
    passengers = [
        (p.index, p.origin, p.destination, p.request_time, p.max_wait, p.max_ride, p.status)
        + (p.pickup_time, p.dropoff_time, p.shuttle)
        for p in world.passengers
    ]
    shuttles = [
        (s.index, s.x, s.y, s.heading, [p.index for p in s.onboard], s.distance, s.load_steps, s.target)
        + (s.guidance.unrestricted,)
        for s in world.shuttles
    ]
    waiting, served = [p.index for p in world.waiting], [p.index for p in world.served]
    return world.t, world.next_release, passengers, waiting, served, shuttles


def assert_same_views(core: FleetParallelEnv, objects: ShuttleParallelEnv, where: str) -> None:
    assert core.agents == objects.agents, where
    assert same(core.state(), objects.state()), f"state() {where}"
    assert same(core.action_masks(), objects.action_masks()), f"action_masks() {where}"
    for agent in objects.possible_agents:
        assert core.stop_targets(agent) == objects.stop_targets(agent), f"stop_targets({agent}) {where}"
    world = core.world
    assert world_record(world) == world_record(objects.world), f"world {where}"
    onboard = [p for s in world.shuttles for p in s.onboard]
    assert all(p is world.passengers[p.index] for p in world.waiting + world.served + onboard), where


def play_side_by_side(options: dict, seed: int, episodes: int, greedy: float) -> list[bool]:
    """Both envs from ``reset(seed=seed)``, then ``reset()`` without a seed, for ``episodes`` whole episodes
    of the same random allowed actions (``greedy``: how often the first listed stop), everything compared
    after every reset and step; whether each episode ended served (terminated)."""
    core, objects = FleetParallelEnv(**options), ShuttleParallelEnv(**options)
    agents, rng, ended = objects.possible_agents, np.random.default_rng(seed), []
    for episode in range(episodes):
        outputs = (core.reset(seed=seed), objects.reset(seed=seed)) if episode == 0 else (core.reset(), objects.reset())
        assert same(*outputs), f"reset of episode {episode}"
        step = 0
        while objects.agents:
            assert_same_views(core, objects, f"at step {step} of episode {episode}")
            masks = np.stack([core.action_masks()[a] for a in agents])[None]
            actions = dict(zip(agents, choose(masks, rng, greedy)[0].tolist()))
            outputs = core.step(actions), objects.step(actions)
            step += 1
            assert same(*outputs), f"step {step} of episode {episode}"
        assert_same_views(core, objects, f"after episode {episode}")
        ended.append(outputs[1][2][agents[0]])
    return ended


# -- the API ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("options", [{"task": "fleet_n4"}, {"task": "corrected", "action_mode": "stop"}])
def test_pettingzoo_parallel_api_test_passes(options):
    parallel_api_test(FleetParallelEnv(**options), num_cycles=300)


def test_pettingzoo_seed_state_and_max_cycles_tests_pass():
    core = {"task": "fleet_n4", "backend": "core"}
    parallel_seed_test(functools.partial(shuttle_v0.parallel_env, **core), num_cycles=300)
    state_test(shuttle_v0.env(**core), num_cycles=300)
    max_cycles_test(
        types.SimpleNamespace(
            parallel_env=functools.partial(shuttle_v0.parallel_env, **core),
            env=functools.partial(shuttle_v0.env, **core),
        )
    )


def test_the_modules_example_runs():
    assert doctest.testmod(parallel).failed == 0


def test_the_face_has_the_per_object_envs_metadata_agents_and_spaces():
    core, objects = FleetParallelEnv(task="fleet_n8"), ShuttleParallelEnv(task="fleet_n8")
    assert core.metadata is objects.metadata and core.render_mode is None
    assert core.possible_agents == objects.possible_agents and core.agents == []
    assert core.state_space == objects.state_space
    for agent in objects.possible_agents:
        assert core.observation_space(agent) == objects.observation_space(agent)
        assert core.observation_space(agent) is core.observation_space(agent)  # cached
        assert core.action_space(agent) == objects.action_space(agent)
    assert core.render() is None and core.close() is None


# -- equal to the per-object env --------------------------------------------------------------------------
@pytest.mark.parametrize("options", COVERED, ids=lambda o: "-".join(map(str, o.values())))
def test_every_covered_task_plays_as_the_per_object_env_over_whole_episodes(options):
    ended = [
        done for seed, greedy in ((0, 0.0), (1, 0.9), (2, 0.5)) for done in play_side_by_side(options, seed, 2, greedy)
    ]
    assert len(ended) == 6


@pytest.mark.slow
@pytest.mark.parametrize("options", COVERED, ids=lambda o: "-".join(map(str, o.values())))
def test_every_covered_task_plays_as_the_per_object_env_on_many_seeds(options):
    for seed in range(10, 40):
        play_side_by_side(options, seed, 2, (seed % 4) / 3)


def test_episodes_end_both_ways_in_the_comparison():
    """The comparison above sees episodes ended served and at the time limit (so both reports are compared)."""
    ended = play_side_by_side({"task": "fleet_n2"}, 1, 3, 0.9) + play_side_by_side({"task": "fleet_n2"}, 0, 1, 0.0)
    assert any(ended) and not all(ended)


@pytest.mark.parametrize(
    "options",
    [
        {"task": "fleet_n4", "action_masks": False},  # observations as plain arrays
        {"task": "fleet_n4", "reward_sharing": "individual", "capacity": 1, "max_ride": 4},
        {"task": "fleet_n2", "grid_size": 3, "start_cells": None, "state_future_requests": 3},
        {"task": "fleet_n4", "initial_requests": 0, "poisson_rate": 1e-9},  # episodes without a request
    ],
    ids=["no-masks", "individual-capacity-1", "small-grid-future", "no-requests"],
)
def test_variations_play_as_the_per_object_env(options):
    play_side_by_side(options, 3, 2, 0.5)


def test_a_first_reset_without_a_seed_draws_fresh_entropy_that_np_random_seed_replays():
    core, objects = FleetParallelEnv(task="fleet_n4"), ShuttleParallelEnv(task="fleet_n4")
    observations, _ = core.reset()
    assert isinstance(core.np_random_seed, int) and core.np_random_seed >= 0
    assert same(objects.reset(seed=core.np_random_seed)[0], observations)
    assert world_record(core.world) == world_record(objects.world)
    assert FleetParallelEnv(task="fleet_n4").np_random_seed != core.np_random_seed


def test_an_assigned_generator_is_drawn_from_at_the_next_reset():
    core, objects = FleetParallelEnv(task="fleet_n4"), ShuttleParallelEnv(task="fleet_n4")
    core.reset(seed=1)
    core.np_random, objects.np_random = np.random.default_rng(5), np.random.default_rng(5)
    assert core.np_random_seed == objects.np_random_seed == -1
    assert same(core.reset(), objects.reset())
    assert world_record(core.world) == world_record(objects.world)


def test_the_world_keeps_one_object_per_request_and_vehicle_all_episode():
    env = FleetParallelEnv(task="fleet_n4")
    env.reset(seed=2)
    world = env.world
    passengers, shuttles = list(world.passengers), list(world.shuttles)
    rng = np.random.default_rng(2)
    while env.agents:
        masks = np.stack(list(env.action_masks().values()))[None]
        env.step(dict(zip(env.possible_agents, choose(masks, rng, 0.9)[0].tolist())))
        assert env.world is world and world.passengers == passengers and world.shuttles == shuttles
    assert world.served and all(p.status == "served" for p in world.served)
    env.reset(seed=2)
    assert env.world is not world  # a new episode, new objects


# -- the planners ---------------------------------------------------------------------------------------
PLANNERS = {
    "random": {},
    "nearest": {},
    "wait_aware": {},
    "dispatch": {},
    "reinsert": {},
    "reinsert_6": {},
    "lookahead_insert": {"scenarios": 2, "horizon": 5},
}


@pytest.mark.parametrize("name", PLANNERS)
def test_the_planners_act_the_same_on_the_face_as_on_the_per_object_env(name):
    options = {**PLANNER_ENV, "task": "fleet_n4", "action_mode": "stop"}  # the core's actions, guidance off
    for seed in (0, 1, 2):
        played = []
        for env in (FleetParallelEnv(**options), ShuttleParallelEnv(**options)):
            steps = []
            result = play_episode(env, make_planner(name, **PLANNERS[name]), seed=seed, on_step=steps.append)
            assert result.finished
            played.append(([(s.actions, s.rewards) for s in steps], result.infos))
        assert same(*played), f"{name} with seed {seed}"


def test_the_ortools_rolling_planner_acts_the_same_on_the_face():
    pytest.importorskip("ortools")
    options = {**PLANNER_ENV, "task": "fleet_n2", "action_mode": "stop"}
    played = []
    for env in (FleetParallelEnv(**options), ShuttleParallelEnv(**options)):
        steps = []
        play_episode(env, make_planner("rolling_ortools"), seed=0, on_step=steps.append, max_steps=60)
        played.append([(s.actions, s.rewards) for s in steps])
    assert same(*played)


# -- bad input --------------------------------------------------------------------------------------------
def _refusal(call) -> tuple[type, str]:
    try:
        call()
    except (ValueError, RuntimeError) as error:
        return type(error), str(error)
    raise AssertionError("not refused")


BEFORE_RESET = {
    "step": lambda env: env.step({a: 0 for a in env.possible_agents}),
    "state": lambda env: env.state(),
    "action_masks": lambda env: env.action_masks(),
    "stop_targets": lambda env: env.stop_targets("shuttle_0"),
    "world": lambda env: env.world,
    "a negative seed": lambda env: env.reset(seed=-1),
    "a float seed": lambda env: env.reset(seed=1.5),
    "options not a mapping": lambda env: env.reset(options=[1]),
    "an unknown option": lambda env: env.reset(options={"senario": []}),
    "an unknown agent's space": lambda env: env.observation_space("shuttle_9"),
    "an agent's space by number": lambda env: env.action_space(0),
}
AFTER_RESET = {
    "actions not a dict": lambda env: env.step([0, 0, 0, 0]),
    "an action missing": lambda env: env.step({"shuttle_0": 0, "shuttle_1": 0, "shuttle_2": 0}),
    "an unknown agent": lambda env: env.step({**dict.fromkeys(env.possible_agents, 0), "shuttle_9": 0}),
    "an action out of range": lambda env: env.step({**dict.fromkeys(env.possible_agents, 0), "shuttle_1": 12}),
    "a negative action": lambda env: env.step({**dict.fromkeys(env.possible_agents, 0), "shuttle_1": -1}),
    "a float action": lambda env: env.step({**dict.fromkeys(env.possible_agents, 0), "shuttle_1": 1.0}),
    "a string action": lambda env: env.step({**dict.fromkeys(env.possible_agents, 0), "shuttle_1": "1"}),
    "an unknown agent's targets": lambda env: env.stop_targets("shuttle_9"),
}


@pytest.mark.parametrize("what", BEFORE_RESET)
def test_bad_input_before_a_reset_is_refused_as_the_per_object_env_refuses_it(what):
    refusals = [
        _refusal(lambda cls=cls: BEFORE_RESET[what](cls(task="fleet_n4")))
        for cls in (FleetParallelEnv, ShuttleParallelEnv)
    ]
    assert refusals[0] == refusals[1]


@pytest.mark.parametrize("what", AFTER_RESET)
def test_bad_input_after_a_reset_is_refused_as_the_per_object_env_refuses_it(what):
    refusals = []
    for cls in (FleetParallelEnv, ShuttleParallelEnv):
        env = cls(task="fleet_n4")
        env.reset(seed=0)
        refusals.append(_refusal(lambda env=env: AFTER_RESET[what](env)))
        env.step(dict.fromkeys(env.possible_agents, 0))  # a refused step changed nothing: the env plays on
    assert refusals[0] == refusals[1]


def test_a_step_after_the_episode_ended_is_refused_as_the_per_object_env_refuses_it():
    refusals = []
    for cls in (FleetParallelEnv, ShuttleParallelEnv):
        env = cls(task="fleet_n2", max_cycles=3)
        env.reset(seed=0)
        while env.agents:
            env.step(dict.fromkeys(env.possible_agents, 0))
        refusals.append(_refusal(lambda env=env: env.step(dict.fromkeys(env.possible_agents, 0))))
    assert refusals[0] == refusals[1] and refusals[0][0] is RuntimeError


def test_what_the_core_does_not_cover_is_refused_in_one_line():
    with pytest.raises(
        ValueError, match=r"^the array fleet core does not cover action_mode='turn' \(it needs 'stop'\)"
    ):
        FleetParallelEnv(task="corrected")
    with pytest.raises(ValueError, match=r"^the array fleet core does not cover render_mode='ansi'"):
        FleetParallelEnv(task="fleet_n4", render_mode="ansi")
    with pytest.raises(ValueError, match=r"^env.n_shuttles must be an integer >= 1, got 0$"):
        FleetParallelEnv(task="fleet_n4", n_shuttles=0)
    env = FleetParallelEnv(task="fleet_n4")
    with pytest.raises(ValueError, match=r"^reset options\['scenario'\] is not covered by the array fleet core"):
        env.reset(options={"scenario": [[0, [0, 0], [1, 1]]]})
    assert env.reset(options={"scenario": None})[0]  # no scenario: the configured demand, as the per-object env


# -- the module face ---------------------------------------------------------------------------------------
def test_parallel_env_keeps_the_per_object_env_by_default_and_takes_the_core_on_request():
    assert type(shuttle_v0.parallel_env(task="fleet_n4")) is ShuttleParallelEnv
    assert type(shuttle_v0.parallel_env(task="fleet_n4", backend="objects")) is ShuttleParallelEnv
    assert type(shuttle_v0.parallel_env(task="fleet_n4", backend="core")) is FleetParallelEnv
    aec = shuttle_v0.env(task="fleet_n4", backend="core")
    aec.reset(seed=0)
    assert aec.observe("shuttle_0")["observation"].shape == (69,)
    with pytest.raises(ValueError, match=r"^backend must be one of 'auto', 'objects', 'core', got 'gpu'$"):
        shuttle_v0.parallel_env(task="fleet_n4", backend="gpu")
    with pytest.raises(ValueError, match=r"^the array fleet core does not cover action_mode='turn'"):
        shuttle_v0.parallel_env(task="corrected", backend="core")
