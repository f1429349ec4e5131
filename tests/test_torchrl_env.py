"""The TorchRL face of the batched core (``shuttle_v0.torchrl_env``): its specs, the same play as the numpy face
on the same seeds and actions through partial resets, seeding, bad input. Needs the torchrl extra, which the
default test venv does not hold: CI step 3 (``.ci/run``, the current releases) runs this file."""

from __future__ import annotations

import doctest

import numpy as np
import pytest

torch = pytest.importorskip("torchrl") and pytest.importorskip("torch")

from tensordict import TensorDict  # noqa: E402  (after the skip: torchrl is optional)
from torchrl.collectors import Collector  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import masp.networks  # noqa: E402
from masp.envs import shuttle_v0  # noqa: E402
from masp.envs import torchrl as torchrl_face  # noqa: E402

SHORT = {"task": "fleet_n4", "max_cycles": 40, "poisson_rate": 0.0, "initial_requests": 1}  # copies end apart


@pytest.mark.parametrize(
    "options",
    [
        {"task": "fleet_n4"},
        {"task": "fleet_n4", "network": masp.networks.random_network(40, seed=1)},
        {"task": "fleet_n4", "backend": "torch"},
    ],
    ids=["grid", "network", "grid-torch-core"],
)
def test_the_specs_pass_torchrls_check(options):
    env = shuttle_v0.torchrl_env(num_envs=3, **options)
    check_env_specs(env, seed=0)
    b, n, a = 3, 4, 12
    features = env.core.single_observation_space["observation"].shape[-1]
    shapes = {
        ("agents", "observation"): (b, n, features),
        ("agents", "action_mask"): (b, n, a),
        "state": (b, env.core.state_space.shape[-1]),
    }
    for key, shape in shapes.items():
        assert env.full_observation_spec[key].shape == shape
    assert env.full_action_spec["agents", "action"].shape == (b, n)
    assert env.full_action_spec["agents", "action"].space.n == a
    assert env.full_reward_spec["agents", "reward"].shape == (b, n, 1)
    for key in ("done", "terminated", "truncated"):
        assert env.full_done_spec[key].shape == (b, 1)
        assert env.full_done_spec["agents", key].shape == (b, n, 1)
    assert env.full_observation_spec["agents", "action_mask"].dtype == torch.bool


def assert_same_views(td, observations, state=None, copies=slice(None)):
    np.testing.assert_array_equal(td["agents", "observation"].numpy()[copies], observations["observation"])
    np.testing.assert_array_equal(td["agents", "action_mask"].numpy()[copies], observations["action_mask"] == 1)
    if state is not None:
        np.testing.assert_array_equal(td["state"].numpy()[copies], state)


@pytest.mark.parametrize(
    ("network", "backend"),
    [(None, "numpy"), (masp.networks.random_network(40, seed=1), "numpy"), (None, "torch")],
    ids=["grid", "network", "grid-torch-core"],
)
def test_the_torchrl_face_plays_the_numpy_face_through_partial_resets(network, backend):
    env = shuttle_v0.torchrl_env(num_envs=6, network=network, backend=backend, **SHORT)
    numpy_face = shuttle_v0.vector_env(num_envs=6, network=network, **SHORT)  # auto-reset, the default
    env.set_seed(3)
    td = env.reset()
    observations, _ = numpy_face.reset(seed=3)
    assert_same_views(td, observations, numpy_face.state())
    rng, partial, ends = np.random.default_rng(0), 0, np.zeros(6, int)
    for _ in range(130):
        actions = (rng.random(observations["action_mask"].shape) * observations["action_mask"]).argmax(-1)
        td["agents", "action"] = torch.as_tensor(actions)
        td, following = env.step_and_maybe_reset(td)
        observations, rewards, terminations, truncations, infos = numpy_face.step(actions)
        after = td["next"]
        np.testing.assert_allclose(after["agents", "reward"].numpy()[..., 0], rewards, rtol=1e-6)
        np.testing.assert_array_equal(after["agents", "terminated"].numpy()[..., 0], terminations)
        np.testing.assert_array_equal(after["agents", "truncated"].numpy()[..., 0], truncations)
        np.testing.assert_array_equal(after["agents", "done"].numpy()[..., 0], terminations | truncations)
        np.testing.assert_array_equal(after["done"].numpy()[:, 0], terminations[:, 0] | truncations[:, 0])
        ended = infos["ended"]
        going = np.setdiff1d(np.arange(6), ended)
        # the ended copies' last views (their final state() the auto-reset face no longer has to compare with)
        assert_same_views(after, infos["final_observation"], copies=ended)
        assert_same_views(after, {k: v[going] for k, v in observations.items()}, numpy_face.state()[going], going)
        assert_same_views(following, observations, numpy_face.state())  # the ended copies restarted, only they
        assert not following["done"].any()
        ends[ended] += 1
        partial += 0 < len(ended) < 6
        td = following
    assert partial >= 5 and ends.min() >= 2


@pytest.mark.parametrize("backend", ["numpy", "torch"])
def test_a_partial_reset_restarts_only_the_copies_named(backend):
    env = shuttle_v0.torchrl_env(num_envs=4, backend=backend, **SHORT)
    env.set_seed(0)
    td = env.reset()
    for _ in range(3):
        td = env.rand_step(td)["next"]
    clock = torch.as_tensor(env.core._state.t).clone()
    td["_reset"] = torch.tensor([[True], [False], [False], [True]])
    reset = env.reset(td.clone())
    np.testing.assert_array_equal(env.core._state.t, [0, clock[1], clock[2], 0])
    for key in (("agents", "observation"), "state"):
        np.testing.assert_array_equal(reset[key][1:3].numpy(), td[key][1:3].numpy())
    td = env.rand_step(td.exclude("_reset"))["next"]
    copy_1 = torch.tensor([False, True, False, False]).reshape(4, 1, 1).expand(4, 4, 1)
    env.reset(TensorDict({"agents": TensorDict({"_reset": copy_1}, (4, 4))}, (4,)))  # the group's key names them too
    np.testing.assert_array_equal(env.core._state.t, [1, 0, clock[2] + 1, 1])


@pytest.mark.parametrize("backend", ["numpy", "torch"])
def test_a_collector_chains_steps_across_partial_resets(backend):
    env = shuttle_v0.torchrl_env(num_envs=4, backend=backend, **SHORT)
    env.set_seed(1)
    collector = Collector(env, None, frames_per_batch=4 * 90, total_frames=4 * 90)
    batch = next(iter(collector))
    collector.shutdown()
    assert batch.shape == (4, 90)
    done = batch["next", "done"][..., 0]
    assert done.any(1).all() and (done.sum(0) < 4).any()  # every copy ended, not all at once
    chained = ~done[:, :-1]  # where a step did not end its copy, the next step starts where it left off
    for key in (("agents", "observation"), "state"):
        np.testing.assert_array_equal(batch["next", key][:, :-1][chained].numpy(), batch[key][:, 1:][chained].numpy())
    assert not batch["done"][:, 1:][done[:, :-1]].any()  # the step after an end starts a fresh episode


def test_seeding_copy_b_with_seed_plus_b():
    env = shuttle_v0.torchrl_env(task="fleet_n4", num_envs=3)
    assert env.set_seed(5, static_seed=True) == 5
    first = env.reset()
    env.set_seed(5)
    again = env.reset()
    assert (first == again).all()
    env.set_seed(6)
    shifted = env.reset()
    np.testing.assert_array_equal(shifted["state"][:2].numpy(), first["state"][1:].numpy())
    with pytest.raises(ValueError, match=r"^seed must be "):
        env.set_seed(-1)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"num_envs": 0}, r"^num_envs must be an integer >= 1, got 0$"),
        ({"num_envs": 2_000_000}, r"^num_envs must be an integer in \[1, 1048576\]"),
        ({"num_envs": 2, "device": "nowhere"}, r"^device must be a torch device such as 'cpu' or 'cuda'"),
        ({"num_envs": 2, "render_mode": "human"}, r"does not cover render_mode='human'"),
        ({"num_envs": 2, "backend": "jax"}, r"^backend must be one of 'numpy', 'torch'"),
        ({"num_envs": 2, "backend": "torch", "network": masp.networks.random_network(9, seed=0)}, r"^network: the"),
    ],
)
def test_bad_input_is_refused_in_one_line(options, message):
    with pytest.raises(ValueError, match=message) as error:
        shuttle_v0.torchrl_env(task="fleet_n4", **options)
    assert "\n" not in str(error.value)


def test_the_modules_example_runs():
    assert doctest.testmod(torchrl_face).failed == 0


@pytest.mark.skipif(torch.cuda.is_available(), reason="refused only where torch sees no CUDA device")
def test_a_cuda_device_without_one_is_refused_before_any_work():
    with pytest.raises(ValueError, match=r"^device is 'cuda:0', but torch sees no CUDA device here"):
        shuttle_v0.torchrl_env(task="fleet_n4", num_envs=2, device="cuda:0")
