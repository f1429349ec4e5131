"""MAPPO's rollout on the fleet's batched array face (masp.algos.mappo.batched) against the per-object copies:
the same steps, the same training, and the choice of backend."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from masp.algos.mappo import MAPPO, MAPPOConfig, SyncParallelVecEnv, VecStep, inspect_env
from masp.algos.mappo.batched import BatchedFleetVecEnv, fleet_batched_factory
from masp.algos.mappo.fleet import shuttle_env_factory

# 4 shuttles on a 4x4 grid with few requests: within 30 steps some copies serve all (terminated) and some run
# out of time (truncated, bootstrapped from their final state), so both endings are played.
SMALL = {
    "task": "fleet_n4",
    "grid_size": 4,
    "start_cells": [(0, 0), (1, 1), (2, 2), (3, 3)],
    "initial_requests": 2,
    "poisson_horizon": 4,
    "max_cycles": 30,
}


def both_backends(env_kwargs: dict, n_envs: int, seed: int):
    """The per-object copies and the batched copies of ``env_kwargs``, reset from seeds seed, seed + 1, ..."""
    spec = inspect_env(shuttle_env_factory(env_kwargs)())
    objects = SyncParallelVecEnv(shuttle_env_factory(env_kwargs), n_envs, spec)
    core = BatchedFleetVecEnv(env_kwargs, n_envs, spec)
    seeds = [seed + i for i in range(n_envs)]
    return objects, core, objects.reset(seeds), core.reset(seeds)


@pytest.mark.parametrize("env_kwargs", [SMALL, {"task": "network_n8", "max_cycles": 25}], ids=["grid", "road network"])
def test_the_batched_copies_step_as_the_per_object_copies(env_kwargs):
    objects, core, first_objects, first_core = both_backends(env_kwargs, 5, seed=3)
    for a, b in zip(first_objects, first_core):
        np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(0)
    masks, endings = first_objects[1], {"terminated": 0, "truncated": 0}
    for _ in range(70):  # more than two episodes of every copy: auto-resets draw on from each copy's generator
        actions = (rng.random(masks.shape) * masks).argmax(-1)
        expected, got = objects.step(actions), core.step(actions)
        for name in ("obs", "masks", "states", "rewards", "terminated", "truncated", "final_obs", "final_states"):
            np.testing.assert_array_equal(getattr(got, name), getattr(expected, name), err_msg=name)
            assert getattr(got, name).dtype == getattr(expected, name).dtype, name
        np.testing.assert_equal(got.episodes, expected.episodes)  # NaN metrics (none served) compare equal
        endings["terminated"] += int(expected.terminated.sum())
        endings["truncated"] += int(expected.truncated.sum())
        masks = expected.masks
    assert endings["truncated"] > 0
    if env_kwargs is SMALL:
        assert endings["terminated"] > 0


def _train(backend: str, env_kwargs: dict) -> tuple[MAPPO, type]:
    config = MAPPOConfig(
        total_timesteps=4 * 20 * 2,
        n_envs=4,
        n_steps=20,
        n_epochs=2,
        n_minibatches=2,
        hidden_sizes=(32, 32),
        critic_input="agent_specific",
        seed=7,
        progress_bar=False,
        env_backend=backend,
    )
    trainer = MAPPO(shuttle_env_factory(env_kwargs), config, fleet_batched_factory(env_kwargs, backend))
    trainer.train()
    stepped = type(trainer.vec_env)
    trainer.close()  # the next episodes restart from seeds derived from (seed, update), as after a resume
    trainer.train(total_timesteps=4 * 20 * 3)
    trainer.close()
    return trainer, stepped


def _same(a: dict, b: dict) -> bool:
    def equal(x, y) -> bool:
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))

    timings = ("charts/env_steps_per_s", "charts/samples_per_s")
    return a.keys() == b.keys() and all(equal(a[k], b[k]) for k in a if k not in timings)


def test_training_on_the_batched_face_gives_the_same_losses_and_parameters():
    (objects, objects_copies), (core, core_copies) = _train("objects", SMALL), _train("core", SMALL)
    assert (objects_copies, core_copies) == (SyncParallelVecEnv, BatchedFleetVecEnv)
    assert len(core.history) == 3
    assert all(_same(a, b) for a, b in zip(objects.history, core.history)), (objects.history, core.history)
    assert objects.n_episodes == core.n_episodes > 0
    for name, nets in (("actor", (objects.actor, core.actor)), ("critic", (objects.critic, core.critic))):
        for (key, mine), (_, theirs) in zip(nets[0].state_dict().items(), nets[1].state_dict().items()):
            assert torch.equal(mine, theirs), f"{name}.{key}"


def test_auto_takes_the_core_where_it_covers_the_options():
    env_fn = shuttle_env_factory(SMALL)
    auto = MAPPO(env_fn, MAPPOConfig(n_envs=2, n_steps=4, env_backend="auto"), fleet_batched_factory(SMALL, "auto"))
    auto._ensure_envs()
    assert isinstance(auto.vec_env, BatchedFleetVecEnv)
    uncovered = {**SMALL, "other_onboard_observed": 1}  # the other shuttles' riders: the per-object env only
    assert fleet_batched_factory(uncovered, "auto") is None
    assert fleet_batched_factory(SMALL, "objects") is None
    objects = MAPPO(
        env_fn, MAPPOConfig(n_envs=2, n_steps=4, env_backend="objects"), fleet_batched_factory(SMALL, "auto")
    )
    objects._ensure_envs()
    assert isinstance(objects.vec_env, SyncParallelVecEnv)


def test_a_backend_that_cannot_be_had_is_refused_in_one_line():
    with pytest.raises(ValueError, match=r"mappo\.env_backend='core': .*other_onboard_observed") as error:
        fleet_batched_factory({**SMALL, "other_onboard_observed": 1}, "core")
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match=r"mappo\.env_backend"):
        MAPPOConfig(env_backend="gpu")
    with pytest.raises(ValueError, match=r"mappo\.env_backend"):
        fleet_batched_factory(SMALL, "gpu")
    with pytest.raises(ValueError, match=r"env_backend='core' needs the env's batched face"):
        MAPPO(shuttle_env_factory(SMALL), MAPPOConfig(env_backend="core"))


def test_the_batched_copies_take_consecutive_seeds_only():
    spec = inspect_env(shuttle_env_factory(SMALL)())
    core = BatchedFleetVecEnv(SMALL, 3, spec)
    with pytest.raises(ValueError, match="3 consecutive seeds"):
        core.reset([0, 2, 4])
    with pytest.raises(ValueError, match="3 consecutive seeds"):
        core.reset([0, 1])
    _, masks, _ = core.reset([5, 6, 7])
    assert isinstance(core.step(masks.argmax(-1)), VecStep)


def test_a_road_network_task_is_sized_and_trained_on_the_core():
    from masp.algos.mappo.fleet import check_mappo_memory

    env = {"task": "network_n8", "max_cycles": 12}
    config = MAPPOConfig(
        total_timesteps=2 * 12, n_envs=2, n_steps=12, n_epochs=1, hidden_sizes=(16,), progress_bar=False
    )
    check_mappo_memory(config, env)  # the network core's sizes, read from one copy
    with pytest.raises(ValueError, match=r"mappo\.n_steps=1000000, mappo\.n_envs=1024, env\.n_shuttles=8"):
        check_mappo_memory(MAPPOConfig(n_envs=1024, n_steps=1_000_000), env)
    trainer = MAPPO(shuttle_env_factory(env), config, fleet_batched_factory(env, "auto"))
    history = trainer.train()
    assert isinstance(trainer.vec_env, BatchedFleetVecEnv) and trainer.n_episodes == 2
    assert history[0]["episode/length"] == 12
    trainer.close()


def test_training_on_the_torch_core_gives_the_same_losses_and_parameters():
    """``env_backend: torch`` (the core on torch tensors, here on the CPU) trains as the numpy core does."""
    from masp.envs.fleet.torch_core import TorchFleetVectorEnv

    spec = inspect_env(shuttle_env_factory(SMALL)())
    copies = fleet_batched_factory(SMALL, "torch")(2, spec)
    assert isinstance(copies.envs, TorchFleetVectorEnv) and copies.takes_tensors
    (core, _), (on_torch, _) = _train("core", SMALL), _train("torch", SMALL)
    assert all(_same(a, b) for a, b in zip(core.history, on_torch.history)), (core.history, on_torch.history)
    assert core.n_episodes == on_torch.n_episodes > 0
    for mine, theirs in ((core.actor, on_torch.actor), (core.critic, on_torch.critic)):
        for (key, a), (_, b) in zip(mine.state_dict().items(), theirs.state_dict().items()):
            assert torch.equal(a, b), key


def test_the_torch_backend_refuses_a_road_network_in_one_line():
    with pytest.raises(ValueError, match=r"^mappo\.env_backend='torch': task 'network_n8' drives on a road network"):
        fleet_batched_factory({"task": "network_n8"}, "torch")
