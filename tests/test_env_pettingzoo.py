"""PettingZoo's own conformance tests, SuperSuit vectorisation into SB3, and Gymnasium's checker."""

import functools
import types

import matplotlib
import numpy as np
import pytest
from pettingzoo.test import max_cycles_test, parallel_api_test, parallel_seed_test, render_test
from pettingzoo.test.state_test import test_state as state_test

from masp.envs import ShuttleGymEnv, shuttle_v0
from masp.envs.shuttle.tasks import TASKS, on_network

matplotlib.use("Agg")

CONFIGS = {
    "paper-faithful": dict(preset="paper", faithful=True),
    "paper-fixed": dict(preset="paper"),
    "fleet-4x20-poisson": dict(
        n_shuttles=4,
        grid_size=20,
        demand="poisson",
        poisson_rate=0.4,
        poisson_horizon=200,
        observation="full",
        stay_action=True,
        reward="service",
        start_cells=[(2, 2), (17, 2), (2, 17), (17, 17)],
    ),
    "fleet-masked-heading": dict(
        n_shuttles=3,
        grid_size=12,
        demand="poisson",
        action_masks=True,
        stay_action=True,
        observation="full",
        observation_frame="heading",
    ),
    "fleet-stop-actions": dict(
        n_shuttles=2,
        grid_size=8,
        demand="poisson",
        action_masks=True,
        stay_action=True,
        observation="full",
        observation_frame="heading",
        action_mode="stop",
        guidance="off",
    ),
    "fleet-stop-targets-future": dict(
        n_shuttles=3,
        grid_size=8,
        demand="poisson",
        action_masks=True,
        stay_action=True,
        observation="full",
        action_mode="stop",
        other_targets_observed=True,
        state_future_requests=5,
    ),
    # every named benchmark task on the grid but "paper", which is paper-faithful above (the road-network
    # tasks play on the array core's face: tests/test_network_face.py)
    **{f"task-{name}": dict(task=name) for name in TASKS if name != "paper" and not on_network(name)},
}


def module_for(kwargs):
    """A module-like object whose env constructors apply ``kwargs`` (PettingZoo tests take modules)."""
    return types.SimpleNamespace(
        parallel_env=functools.partial(shuttle_v0.parallel_env, **kwargs),
        env=functools.partial(shuttle_v0.env, **kwargs),
        raw_env=functools.partial(shuttle_v0.raw_env, **kwargs),
    )


@pytest.mark.parametrize("name", CONFIGS)
def test_parallel_api(name):
    parallel_api_test(shuttle_v0.parallel_env(**CONFIGS[name]), num_cycles=600)


@pytest.mark.parametrize("name", CONFIGS)
def test_parallel_seed(name):
    parallel_seed_test(functools.partial(shuttle_v0.parallel_env, **CONFIGS[name]), num_cycles=300)


@pytest.mark.parametrize("name", CONFIGS)
def test_max_cycles(name):
    max_cycles_test(module_for(CONFIGS[name]))


@pytest.mark.parametrize("name", CONFIGS)
def test_render(name):
    render_test(functools.partial(shuttle_v0.env, **CONFIGS[name]))


@pytest.mark.parametrize("name", CONFIGS)
def test_state(name):
    state_test(shuttle_v0.env(**CONFIGS[name]), num_cycles=300)
    env = shuttle_v0.parallel_env(**CONFIGS[name])
    env.reset(seed=3)
    assert env.state_space.contains(env.state())
    for _ in range(50):
        if not env.agents:
            break
        env.step({a: env.action_space(a).sample() for a in env.agents})
        assert env.state_space.contains(env.state())


def test_metadata_and_cached_spaces():
    env = shuttle_v0.parallel_env()
    assert env.metadata["name"] == "shuttle_v0"
    assert env.metadata["is_parallelizable"] is True
    assert set(env.metadata["render_modes"]) == {"human", "rgb_array", "ansi"}
    assert env.observation_space("shuttle_0") is env.observation_space("shuttle_0")
    assert env.action_space("shuttle_0") is env.action_space("shuttle_0")


def test_gym_view_passes_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env

    check_env(ShuttleGymEnv(preset="paper"), warn=True)
    check_env(ShuttleGymEnv(preset="paper", faithful=True), warn=True)
    check_env(ShuttleGymEnv(observation="full", stay_action=True), warn=True)


def test_supersuit_vector_env_trains_sb3_ppo():
    import supersuit as ss
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    env = shuttle_v0.parallel_env(
        n_shuttles=2,
        grid_size=8,
        demand="poisson",
        poisson_rate=0.2,
        poisson_horizon=60,
        observation="full",
        max_cycles=120,
    )
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="stable_baselines3")
    # SuperSuit's ConcatVecEnv has no seed(), which PPO(seed=...) calls, so seed torch/numpy directly.
    set_random_seed(0)
    model = PPO("MlpPolicy", vec, n_steps=256, batch_size=256, n_epochs=2, verbose=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=3000)
    assert model.num_timesteps >= 3000
    changed = any(not np.allclose(b, p.detach()) for b, p in zip(before, model.policy.parameters()))
    assert changed
    vec.close()


def test_gym_info_carries_the_action_mask_and_action_masks_returns_the_same():
    # At (5, 5) facing north with the only target due north, only "forward" moves; after a blocked
    # left turn (now facing west) only "right" does (as in test_env_rules).
    scenario = [{"origin": [5, 8], "destination": [0, 8], "request_time": 0}]
    env = ShuttleGymEnv(scenario=scenario)
    _, info = env.reset(seed=0)
    assert info["action_mask"].tolist() == [1, 0, 0] and info["action_mask"].dtype == np.int8
    _, _, _, _, info = env.step(1)
    assert info["action_mask"].tolist() == [0, 0, 1]
    np.testing.assert_array_equal(info["action_mask"], env.action_masks())


@pytest.mark.parametrize("faithful", [True, False])
def test_gym_info_mask_matches_the_parallel_env_mask_every_step_to_the_end(faithful):
    env = ShuttleGymEnv(preset="paper", faithful=faithful)
    masked = shuttle_v0.parallel_env(preset="paper", faithful=faithful, action_masks=True)
    _, info = env.reset(seed=3)
    observations, _ = masked.reset(seed=3)
    done = False
    while not done:
        mask = info["action_mask"]
        np.testing.assert_array_equal(mask, env.action_masks())
        np.testing.assert_array_equal(mask, observations["shuttle_0"]["action_mask"])
        action = int(np.flatnonzero(mask)[0])
        _, _, terminated, truncated, info = env.step(action)
        observations, *_ = masked.step({"shuttle_0": action})
        done = terminated or truncated
    assert "episode" in info and "action_mask" in info


def test_gymnasium_make_builds_the_single_shuttle_view():
    import gymnasium

    import masp.envs  # noqa: F401 - registers masp/Shuttle-v0

    env = gymnasium.make("masp/Shuttle-v0", preset="paper", faithful=True)
    direct = ShuttleGymEnv(preset="paper", faithful=True)
    (obs, _), (expected, _) = env.reset(seed=3), direct.reset(seed=3)
    np.testing.assert_array_equal(obs, expected)
    for action in [0, 1, 2, 0, 0]:
        step, direct_step = env.step(action), direct.step(action)
        np.testing.assert_array_equal(step[0], direct_step[0])
        assert step[1:4] == direct_step[1:4]


# An install without the render extra, as import sees it; then Gymnasium's full checker (every advertised render
# mode made and drawn, through the registry's spec) and PettingZoo's parallel API test. In a subprocess, as the
# env's metadata is fixed when the package is imported.
CORE_INSTALL_CHECK = """
import sys
if {blocked}:
    sys.modules["PIL"] = sys.modules["matplotlib"] = None
import gymnasium
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test
from masp.envs import shuttle_v0
print(shuttle_v0.parallel_env().metadata["render_modes"])
check_env(gymnasium.make("masp/Shuttle-v0", preset="paper").unwrapped)
parallel_api_test(shuttle_v0.parallel_env(preset="paper"), num_cycles=100)
"""


@pytest.mark.parametrize(
    "blocked, advertised", [(True, "['ansi']"), (False, "['human', 'rgb_array', 'ansi']")], ids=["core", "render"]
)
def test_gymnasium_check_env_with_its_render_check_passes_with_and_without_the_render_extra(blocked, advertised):
    import os
    import subprocess
    import sys

    code = CORE_INSTALL_CHECK.format(blocked=blocked)
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"}
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.splitlines()[0] == advertised


def requests(passengers) -> list[tuple]:
    return [(p.origin, p.destination, p.request_time) for p in passengers]


def test_np_random_is_the_generator_the_demand_is_drawn_from():
    from masp.envs.shuttle.demand import generate_demand

    env = shuttle_v0.parallel_env(n_shuttles=2, demand="poisson", poisson_rate=0.3)
    env.reset(seed=5)
    expected = np.random.default_rng(5)
    assert requests(env.world.passengers) == requests(generate_demand(env.config, expected))
    assert isinstance(env.np_random, np.random.Generator) and env.np_random_seed == 5
    assert env.np_random.bit_generator.state == expected.bit_generator.state
    env.reset()  # a reset without a seed draws on from the same generator
    assert requests(env.world.passengers) == requests(generate_demand(env.config, expected))
    assert env.np_random_seed == 5
    env.np_random = np.random.default_rng(9)  # an assigned generator draws the next episode; its seed is unknown
    env.reset()
    assert requests(env.world.passengers) == requests(generate_demand(env.config, np.random.default_rng(9)))
    assert env.np_random_seed == -1


def test_an_unseeded_first_episode_replays_from_np_random_seed():
    env = shuttle_v0.parallel_env(demand="poisson", poisson_rate=0.3)
    env.reset()
    seed = env.np_random_seed
    assert isinstance(seed, int) and seed >= 0
    replay = shuttle_v0.parallel_env(demand="poisson", poisson_rate=0.3)
    replay.reset(seed=seed)
    assert requests(replay.world.passengers) == requests(env.world.passengers)


def test_the_gym_view_shares_the_parallel_envs_generator_and_takes_a_numpy_seed():
    env = ShuttleGymEnv(demand="poisson", poisson_rate=0.3)
    env.reset(seed=np.int64(4))  # Gymnasium's own seeding refuses numpy integers
    assert env.np_random is env.parallel.np_random and env.np_random_seed == 4
    assert env.unwrapped._np_random is env.parallel.np_random  # what Gymnasium's check_env compares
    direct = shuttle_v0.parallel_env(demand="poisson", poisson_rate=0.3)
    direct.reset(seed=4)
    assert requests(env.parallel.world.passengers) == requests(direct.world.passengers)
    env.np_random = np.random.default_rng(1)
    assert env.parallel.np_random_seed == -1
