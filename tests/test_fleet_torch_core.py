"""The array core on torch tensors (masp/envs/fleet/torch_core) against the numpy core, on the CPU: whole runs
step for step on the same seeds (observations, masks, state(), rewards, terminations, truncations, the ended
copies, their final observations and episode records) on every grid fleet task and variations of it, with and
without auto-reset; planted bugs caught; its refusals."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

torch = pytest.importorskip("torch")

from masp.envs import shuttle_v0  # noqa: E402
from masp.envs.fleet.compare import choose  # noqa: E402
from masp.envs.fleet.torch_core import TorchFleetVectorEnv, dynamics  # noqa: E402

FLEET_TASKS = ("fleet_n2", "fleet_n4", "fleet_n8", "fleet_n16")


def _equal(numpy_value, torch_value, what: str, step: int) -> None:
    got = torch_value.numpy() if isinstance(torch_value, torch.Tensor) else np.asarray(torch_value)
    assert got.dtype == np.asarray(numpy_value).dtype, f"{what}: {got.dtype} at step {step}"
    np.testing.assert_array_equal(got, numpy_value, err_msg=f"{what} differ at step {step}")


def play_faces(task, copies: int, seed: int, steps: int, greedy: float, autoreset: bool = True, **options) -> int:
    """Step the numpy face and the torch face on the same seeds and actions, every output compared; the number
    of episodes that ended."""
    numpy_face = shuttle_v0.vector_env(task=task, num_envs=copies, autoreset=autoreset, **options)
    torch_face = TorchFleetVectorEnv(task=task, num_envs=copies, autoreset=autoreset, **options)
    expected, _ = numpy_face.reset(seed=seed)
    observations, _ = torch_face.reset(seed=seed)
    rng, ended_total = np.random.default_rng(seed), 0
    for step in range(steps):
        for name, value in expected.items():
            _equal(value, observations[name], name, step)
        _equal(numpy_face.state(), torch_face.state(), "state()", step)
        actions = choose(expected["action_mask"], rng, greedy)
        expected, *outcome, infos = numpy_face.step(actions)
        observations, *played, played_infos = torch_face.step(torch.as_tensor(actions))
        for what, want, got in zip(("rewards", "terminations", "truncations"), outcome, played):
            _equal(want, got, what, step)
        ended = infos["ended"]
        _equal(ended, played_infos["ended"], "ended copies", step)
        for name, value in infos["final_observation"].items():
            _equal(value, played_infos["final_observation"][name], f"final {name}", step)
        for want, got in zip(infos["episode"], played_infos["episode"], strict=True):
            assert got["l"] == want["l"] and np.array_equal(got["r"], want["r"]), f"episode record at step {step}"
            assert repr(got["metrics"]) == repr(want["metrics"]), f"episode metrics at step {step}"  # NaN == NaN
        ended_total += len(ended)
        if len(ended) and not autoreset:
            expected, _ = numpy_face.reset(copies=ended)
            observations, _ = torch_face.reset(copies=ended)
    return ended_total


@pytest.mark.parametrize("task", FLEET_TASKS)
def test_every_grid_fleet_task_plays_as_the_numpy_core_step_for_step(task):
    steps = shuttle_v0.TASKS[task].options["max_cycles"] + 20  # past the horizon: ends and auto-resets
    assert play_faces(task, copies=6, seed=7, steps=steps, greedy=0.8) >= 6


@pytest.mark.parametrize(
    "options",
    [
        {"grid_size": 3, "start_cells": None, "capacity": 2},  # crowded cells, fewer seats than listed slots
        {"reward_sharing": "team", "state_future_requests": 3, "max_ride": 5},
        {"max_wait": 6, "max_cycles": 80},  # requests leave unserved
        {"start_headings": ["east", "south", "west", "north"], "max_waiting_observed": 2, "service_reward_scale": 0.3},
        {"demand": "paper", "n_shuttles": 3, "start_cells": None, "grid_size": (5, 8), "max_cycles": 120},
        {"n_shuttles": 1, "start_cells": None, "poisson_rate": 0.0},  # one vehicle, four requests
    ],
)
def test_variations_play_as_the_numpy_core_with_and_without_auto_reset(options):
    steps = options.get("max_cycles", 150) + 30
    assert play_faces("fleet_n4", copies=4, seed=11, steps=steps, greedy=0.8, **options) >= 4
    assert play_faces("fleet_n4", copies=4, seed=12, steps=steps, greedy=0.8, autoreset=False, **options) >= 4


@given(
    seed=st.integers(0, 2**31),
    n=st.integers(1, 5),
    side=st.integers(2, 6),
    capacity=st.integers(1, 4),
    rate=st.floats(0.0, 2.0),
    greedy=st.floats(0.0, 1.0),
    autoreset=st.booleans(),
)
def test_random_fleets_play_as_the_numpy_core(seed, n, side, capacity, rate, greedy, autoreset):
    options = {"n_shuttles": n, "grid_size": side, "start_cells": None, "capacity": capacity, "poisson_rate": rate}
    options.update(poisson_horizon=10, max_cycles=20)
    play_faces("fleet_n4", copies=3, seed=seed, steps=45, greedy=greedy, autoreset=autoreset, **options)


def test_the_detours_are_summed_in_boarding_order_on_both_cores():
    """Two riders leave one vehicle in the same step, the later boarded in the lower seat and with the lower
    request number: the float detours are added in boarding order, as the per-object env adds them, where the
    seat or request order gives another last bit."""
    from masp.envs.fleet import dynamics as numpy_dynamics

    earlier, later = 5 / 1, 4 / 3  # ride / trip of the rider boarded first (request 1) and second (request 0)
    assert (0.1 + earlier) + later != (0.1 + later) + earlier  # the order shows
    for face, module in ((shuttle_v0.vector_env, numpy_dynamics), (TorchFleetVectorEnv, dynamics)):
        env = face(task="fleet_n2", num_envs=1)
        env.reset(seed=0)
        state, lib = env._state, (torch if module is dynamics else np)
        state.detours[0], state.t[0] = 0.1, 10
        state.origin[0, :2], state.destination[0, :2] = lib.asarray([0, 0]), lib.asarray([3, 1])  # trips 3, 1
        state.pickup_time[0, :2] = lib.asarray([6, 5])
        in_seat_order = [lib.asarray([0, 0]), lib.asarray([0, 0]), lib.asarray([0, 1])]  # copy, vehicle, request
        module._tally(state, env.config, *in_seat_order)
        assert float(state.detours[0]) == (0.1 + earlier) + later, face


def test_a_planted_bug_in_the_torch_step_is_caught(monkeypatch):
    """The waiting charge of the reward halved on the torch side only: the first step shows it."""
    rewards = dynamics.rewards
    monkeypatch.setattr(dynamics, "rewards", lambda state, config: rewards(state, config) * 0.5)
    with pytest.raises(AssertionError, match="rewards differ at step 0"):
        play_faces("fleet_n2", copies=2, seed=0, steps=5, greedy=0.5)


def test_the_torch_face_refuses_what_it_does_not_play_in_one_line():
    with pytest.raises(ValueError, match="drives on a road network"):
        TorchFleetVectorEnv(task="fleet_n1000")
    with pytest.raises(ValueError, match="device must be a torch device"):
        TorchFleetVectorEnv(task="fleet_n4", device="gpu0")
    with pytest.raises(ValueError, match="num_envs"):
        TorchFleetVectorEnv(task="fleet_n4", num_envs=0)
    env = TorchFleetVectorEnv(task="fleet_n4", num_envs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must be integers of shape \(2, 4\)"):
        env.step(torch.zeros((2, 4)))
    with pytest.raises(ValueError, match=r"actions must be in \[0, 12\)"):
        env.step(torch.full((2, 4), 12))
    observations, *_ = env.step(np.zeros((2, 4), np.int64))  # numpy actions are read as well
    assert observations["observation"].device.type == "cpu"


def test_a_fleet_too_big_for_the_devices_free_memory_is_refused_before_allocating(monkeypatch):
    from masp.envs.fleet.torch_core.state import check_device_memory
    from masp.envs.shuttle.config import build_config

    config = build_config(task="fleet_n4")
    monkeypatch.setattr(torch.cuda, "mem_get_info", lambda device: (2**28, 80 * 2**30))  # 256 MiB free
    check_device_memory(config, 1_000, 50, torch.device("cuda:0"))  # a few MiB
    with pytest.raises(ValueError, match=r"^num_envs=100000: the torch core's arrays would take about 0.6. GiB on"):
        check_device_memory(config, 100_000, 50, torch.device("cuda:0"))  # within masp's bound of the host's
    check_device_memory(config, 100_000, 50, torch.device("cpu"))  # the CPU: masp's own bound only


def test_the_modules_example_runs():
    import doctest

    from masp.envs.fleet.torch_core import vector

    result = doctest.testmod(vector)
    assert result.attempted == 6 and result.failed == 0
