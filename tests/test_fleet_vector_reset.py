"""The batched face without auto-reset (``vector_env(..., autoreset=False)``) and its partial resets
(``reset(copies=...)``), which the TorchRL face plays on; and ``shuttle_v0``'s lazy door to that face, refused
in one line without the torchrl extra (test_env_imports checks that importing shuttle_v0 imports no torch)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from masp.envs import shuttle_v0
from masp.envs.fleet import network_observation, observation
from masp.networks import random_network

# Small episodes that end at different steps: one request and no Poisson demand, so that a copy whose vehicles
# serve it ends early (terminated) while the others run to the horizon (truncated).
SHORT = {"task": "fleet_n4", "max_cycles": 40, "poisson_rate": 0.0, "initial_requests": 1}


def allowed_actions(masks: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """[B, N] a random allowed action of each vehicle."""
    return (rng.random(masks.shape) * masks).argmax(-1)


def state_now(env) -> np.ndarray:
    """[B, state_size] the centralized state read from the arrays as they are now (no views kept)."""
    if env.network is None:
        return observation.global_state(env._state, env.config, observation.Views(env._state, env.config))
    views = network_observation.NetworkViews(env._state, env.config, env._motion)
    return network_observation.global_state(env._state, env.config, views)


@pytest.mark.parametrize("network", [None, random_network(40, seed=1)], ids=["grid", "network"])
def test_resetting_the_ended_copies_plays_what_the_auto_reset_plays(network):
    auto = shuttle_v0.vector_env(num_envs=6, network=network, **SHORT)
    manual = shuttle_v0.vector_env(num_envs=6, network=network, autoreset=False, **SHORT)
    expected, _ = auto.reset(seed=3)
    observations, _ = manual.reset(seed=3)
    rng, partial, ends = np.random.default_rng(0), 0, np.zeros(6, int)
    for _ in range(130):
        actions = allowed_actions(expected["action_mask"], rng)
        expected, *outcome, infos = auto.step(actions)
        observations, *played, played_infos = manual.step(actions)
        for want, got in zip(outcome, played):  # rewards, terminations, truncations
            np.testing.assert_array_equal(got, want)
        ended = infos["ended"]
        np.testing.assert_array_equal(played_infos["ended"], ended)
        for name, final in infos["final_observation"].items():  # the step returns the ended copies' last views
            np.testing.assert_array_equal(observations[name][ended], final)
        assert [e["l"] for e in played_infos["episode"]] == [e["l"] for e in infos["episode"]]
        if len(ended):
            ends[ended] += 1
            partial += len(ended) < 6
            observations, _ = manual.reset(copies=ended)
        for name, value in expected.items():
            np.testing.assert_array_equal(observations[name], value)
        np.testing.assert_array_equal(manual.state(), auto.state())
        np.testing.assert_array_equal(auto.state(), state_now(auto))  # the views kept are not stale
    assert partial >= 5 and ends.min() >= 2  # partial resets happened, every copy ended twice or more


def test_a_partial_reset_leaves_the_other_copies_and_the_arrays_returned_before():
    env = shuttle_v0.vector_env(num_envs=4, autoreset=False, **SHORT)
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(5):
        before, *_ = env.step(allowed_actions(env._observations["action_mask"], rng))
    kept = {name: value.copy() for name, value in before.items()}
    state = env.state()
    mask = np.array([False, True, False, True])
    after, infos = env.reset(copies=mask)
    assert infos == {}
    for name, value in kept.items():
        np.testing.assert_array_equal(before[name], value)  # not written into
        np.testing.assert_array_equal(after[name][~mask], value[~mask])
    np.testing.assert_array_equal(env.state()[~mask], state[~mask])
    fresh, _ = shuttle_v0.vector_env(num_envs=4, **SHORT).reset(seed=0)
    assert not np.array_equal(after["observation"][mask], fresh["observation"][mask])  # drawn on, not reseeded
    np.testing.assert_array_equal(env._state.t, [5, 0, 5, 0])


def test_a_seeded_partial_reset_reseeds_the_copies_it_restarts():
    env = shuttle_v0.vector_env(num_envs=4, autoreset=False, **SHORT)
    env.reset(seed=0)
    env.step(np.zeros((4, 4), np.int64))
    observations, _ = env.reset(seed=7, copies=[2, 0])
    fresh, _ = shuttle_v0.vector_env(num_envs=4, **SHORT).reset(seed=7)
    for name in ("observation", "action_mask"):
        np.testing.assert_array_equal(observations[name][[0, 2]], fresh[name][[0, 2]])
    np.testing.assert_array_equal(env._state.t, [0, 1, 0, 1])


def test_an_ended_copy_must_be_reset_before_the_next_step():
    env = shuttle_v0.vector_env(num_envs=2, autoreset=False, task="fleet_n4", max_cycles=2)
    env.reset(seed=0)
    actions = np.zeros((2, 4), np.int64)
    env.step(actions)
    _, _, _, truncations, infos = env.step(actions)
    assert truncations.all() and list(infos["ended"]) == [0, 1]
    with pytest.raises(RuntimeError, match=r"copies \[0, 1\] ended: reset\(copies=...\)"):
        env.step(actions)
    env.reset(copies=[0])
    with pytest.raises(RuntimeError, match=r"copies \[1\] ended"):
        env.step(actions)
    env.reset(copies=np.array([False, True]))
    env.step(actions)  # both restarted


def test_bad_copies_and_autoreset_are_refused_in_one_line():
    env = shuttle_v0.vector_env(num_envs=3, autoreset=False, task="fleet_n4")
    with pytest.raises(RuntimeError, match=r"reset\(copies=...\) called before reset\(\)"):
        env.reset(copies=[0])
    env.reset(seed=0)
    cases = [
        (np.array([True, False]), r"copies must be a bool mask of shape \(3,\), got \(2,\)"),
        ([0, 3], r"copies must be indices in \[0, 3\), got \[0, 3\]"),
        ([-1], r"copies must be indices in \[0, 3\), got \[-1\]"),
        ([[0, 1]], r"copies must be a \[B\] bool mask or a list of copy indices, got \[\[0, 1\]\]"),
        ([0.5], r"copies must be a \[B\] bool mask or a list of copy indices"),
    ]
    for copies, message in cases:
        with pytest.raises(ValueError, match=message):
            env.reset(copies=copies)
    with pytest.raises(ValueError, match=r"^autoreset must be True or False, got 'no'$"):
        shuttle_v0.vector_env(task="fleet_n4", autoreset="no")
    observations, _ = env.reset(copies=[])  # nothing restarted
    assert observations["observation"].shape == (3, 4, 69)


def test_the_torchrl_face_without_its_extra_is_refused_in_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "masp.envs.torchrl", None)  # its import fails, as without torchrl
    with pytest.raises(ImportError, match=r'^torchrl_env needs the torchrl extra: pip install "masp\[torchrl\]"'):
        shuttle_v0.torchrl_env(task="fleet_n4", num_envs=2)
