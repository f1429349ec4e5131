"""MAPPO on the shuttle env: a short seeded run learns a small fleet task, and bad setups fail clearly."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from small_envs import SMALL_FLEET

from masp.algos.cloning.recording import make_expert, observation_array, observation_space_part, record_fleet
from masp.algos.mappo import MAPPO, MAPPOConfig, MAPPOPolicy, evaluate_policy
from masp.algos.mappo.fleet import FleetPretrainConfig, pretrain_mappo, shuttle_env_factory
from masp.core.episode import RandomPolicy
from masp.core.extras import EXTRAS, MissingExtraError
from masp.core.yaml_config import load_yaml
from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.train import check_config


def small_config(**overrides) -> MAPPOConfig:
    # The fleet configs' settings (short credit horizon, agent-specific critic, several mini-batches),
    # sized so the run takes seconds.
    values = dict(
        total_timesteps=16_000,
        n_envs=8,
        n_steps=30,
        n_epochs=10,
        n_minibatches=4,
        actor_lr=1e-3,
        critic_lr=1e-3,
        gamma=0.95,
        gae_lambda=0.8,
        critic_input="agent_specific",
        hidden_sizes=(64, 64),
        seed=0,
        torch_threads=1,
        progress_bar=False,
    )
    return MAPPOConfig(**{**values, **overrides})


def test_short_mappo_run_beats_random_policy():
    env_fn = shuttle_env_factory(SMALL_FLEET)
    trainer = MAPPO(env_fn, small_config())
    random_return = evaluate_policy(env_fn, RandomPolicy(), n_episodes=40, seed=10_000)
    trainer.train()
    trainer.close()
    trained_return = evaluate_policy(env_fn, trainer.policy(deterministic=True), n_episodes=40, seed=10_000)
    # Returns are minus 0.1 per passenger per step in the system: higher is better.
    assert trained_return > random_return + 1.0, (trained_return, random_return)


def test_zero_shuttles_is_rejected():
    with pytest.raises(ValueError, match="n_shuttles"):
        ShuttleParallelEnv(**{**SMALL_FLEET, "n_shuttles": 0, "start_cells": None})
    with pytest.raises(ValueError, match="n_shuttles"):
        shuttle_env_factory({**SMALL_FLEET, "n_shuttles": 0, "start_cells": None})


def test_policy_on_an_env_with_another_observation_size_is_rejected():
    policy = MAPPO(shuttle_env_factory(SMALL_FLEET), small_config()).policy()
    other = ShuttleParallelEnv(**{**SMALL_FLEET, "max_waiting_observed": 5})
    observations, _ = other.reset(seed=0)
    with pytest.raises(ValueError, match="expected"):
        policy.act(observations)


def test_checkpoint_for_another_env_is_rejected(tmp_path):
    trainer = MAPPO(shuttle_env_factory(SMALL_FLEET), small_config(total_timesteps=240))
    trainer.train()
    path = tmp_path / "small.pt"
    trainer.save(path)
    trainer.close()
    bigger = MAPPO(shuttle_env_factory({**SMALL_FLEET, "max_waiting_observed": 5}), small_config())
    with pytest.raises(ValueError, match="different environment"):
        bigger.load(path)
    # The saved policy itself refuses observations of the wrong size.
    policy = MAPPOPolicy.from_checkpoint(path)
    observations, _ = ShuttleParallelEnv(**{**SMALL_FLEET, "max_waiting_observed": 5}).reset(seed=0)
    with pytest.raises(ValueError, match="expected"):
        policy.act(observations)


def test_cloning_a_planner_into_the_shared_actor_then_dagger_rounds(tmp_path):
    env = {**SMALL_FLEET, "observation_frame": "heading"}
    trainer = MAPPO(shuttle_env_factory(env), small_config(total_timesteps=240))
    config = FleetPretrainConfig(
        expert="nearest",
        n_episodes=40,
        noise=0.1,
        epochs=40,
        batch_size=256,
        dagger_rounds=2,
        dagger_episodes=10,
        dagger_epochs=5,
    )
    record, _ = pretrain_mappo(trainer, config, env, progress=False)
    data = record_fleet(env, "nearest", 20, seed=777)  # episodes the clone was not fitted on
    with torch.no_grad():
        logits = trainer.actor(torch.as_tensor(data["obs"]), torch.as_tensor(data["masks"], dtype=torch.bool))
    held_out = trainer.agreement(data["obs"], data["masks"], data["actions"])
    assert held_out == pytest.approx(float((logits.argmax(-1).numpy() == data["actions"]).mean()))
    assert held_out > 0.6, held_out
    first, second = record["rounds"]
    assert first["samples"] < second["samples"]
    trainer.close()


def test_fleet_recording_with_worker_processes_equals_one_process():
    one = record_fleet(SMALL_FLEET, "reinsert", 5, seed=3, noise=0.3)
    two = record_fleet(SMALL_FLEET, "reinsert", 5, seed=3, noise=0.3, workers=2)
    for key in one:
        np.testing.assert_array_equal(one[key], two[key])
    with pytest.raises(ValueError, match="by name"):
        record_fleet(SMALL_FLEET, make_expert("reinsert"), 5, seed=3, workers=2)


def test_a_learner_sees_the_observation_entry_of_a_masked_observation_and_its_space():
    env = ShuttleParallelEnv(**SMALL_FLEET)  # stop actions: observations are dicts with an action mask
    observations, _ = env.reset(seed=0)
    agent = env.possible_agents[0]
    space = observation_space_part(env.observation_space(agent))
    assert space is env.observation_space(agent)["observation"]
    assert space.contains(observation_array(observations[agent]))
    plain = ShuttleParallelEnv(**{**SMALL_FLEET, "action_mode": "turn", "action_masks": False})
    assert observation_space_part(plain.observation_space(agent)) is plain.observation_space(agent)


def test_a_recording_worker_runs_torch_on_one_thread_and_imports_no_torch(monkeypatch):
    from masp.algos.cloning import recording

    threads = []
    monkeypatch.setattr(torch, "set_num_threads", threads.append)
    recording._one_torch_thread()
    assert threads == [1]
    monkeypatch.delitem(sys.modules, "torch")  # a worker whose expert needs no torch does not import it
    recording._one_torch_thread()
    assert threads == [1] and "torch" not in sys.modules


def test_a_dagger_recording_with_worker_processes_equals_one_process():
    trainer = MAPPO(shuttle_env_factory(SMALL_FLEET), small_config())
    learner = trainer.policy(deterministic=False)  # sampled actions: each episode's draws seeded by its seed
    one = record_fleet(SMALL_FLEET, "reinsert", 5, seed=3, noise=0.3, executor=learner)
    two = record_fleet(SMALL_FLEET, "reinsert", 5, seed=3, noise=0.3, executor=learner, workers=2)
    trainer.close()
    for key in one:
        np.testing.assert_array_equal(one[key], two[key])
    expert_driven = record_fleet(SMALL_FLEET, "reinsert", 5, seed=3, noise=0.3)
    assert one["obs"].shape != expert_driven["obs"].shape or (one["obs"] != expert_driven["obs"]).any()


def test_an_expert_with_options_labels_with_them_in_every_worker():
    env = {**SMALL_FLEET, "poisson_rate": 0.3, "poisson_horizon": 10}  # a future to look ahead at
    look = {"scenarios": 4, "horizon": 20}
    one = record_fleet(env, "lookahead_insert", 3, seed=3, noise=0.3, expert_options=look)
    two = record_fleet(env, "lookahead_insert", 3, seed=3, noise=0.3, workers=2, expert_options=look)
    for key in one:
        np.testing.assert_array_equal(one[key], two[key])
    short = record_fleet(env, "lookahead_insert", 3, seed=3, noise=0.3, expert_options={"scenarios": 1, "horizon": 1})
    assert one["actions"].shape != short["actions"].shape or (one["actions"] != short["actions"]).any()


def test_annealed_clone_rate_falls_linearly_to_zero_over_its_epochs(monkeypatch):
    data = record_fleet(SMALL_FLEET, "reinsert", 2, seed=0)
    trainer = MAPPO(shuttle_env_factory(SMALL_FLEET), small_config())
    rates = []
    step = torch.optim.Adam.step

    def recording_step(self, *args, **kwargs):
        rates.append(self.param_groups[0]["lr"])
        return step(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", recording_step)
    batch = -(-data["actions"].size // 4)  # four batches an epoch
    trainer.clone(data["obs"], data["masks"], data["actions"], 2, batch, 1e-2, anneal_lr=True)
    np.testing.assert_allclose(rates, 1e-2 * (1 - np.arange(8) / 8))
    rates.clear()
    trainer.clone(data["obs"], data["masks"], data["actions"], 2, batch, 1e-2)
    assert rates == [1e-2] * 8
    trainer.close()


def test_clone_refuses_expert_actions_the_mask_forbids():
    trainer = MAPPO(shuttle_env_factory(SMALL_FLEET), small_config())
    data = record_fleet(SMALL_FLEET, "dispatch", 2, seed=0)
    data["masks"][0, 0, data["actions"][0, 0]] = 0
    with pytest.raises(ValueError, match="forbidden by their action mask"):
        trainer.clone(data["obs"], data["masks"], data["actions"], 1, 64, 1e-3)


def test_critic_warmup_updates_leave_the_actor_alone():
    trainer = MAPPO(shuttle_env_factory(SMALL_FLEET), small_config(total_timesteps=480, critic_warmup_updates=2))
    actor = [p.detach().clone() for p in trainer.actor.parameters()]
    critic = [p.detach().clone() for p in trainer.critic.parameters()]
    trainer.train(total_timesteps=480)  # two updates of 8 copies x 30 steps
    assert all(torch.equal(a, b) for a, b in zip(actor, trainer.actor.parameters()))
    assert not all(torch.equal(a, b) for a, b in zip(critic, trainer.critic.parameters()))
    trainer.train(total_timesteps=720)  # the third update moves the actor
    assert not all(torch.equal(a, b) for a, b in zip(actor, trainer.actor.parameters()))
    trainer.close()


def test_bad_pretrain_values_name_the_field():
    with pytest.raises(ValueError, match=r"pretrain\.expert"):
        FleetPretrainConfig(expert="oracle")
    with pytest.raises(ValueError, match=r"pretrain\.noise"):
        FleetPretrainConfig(noise=1.0)
    with pytest.raises(ValueError, match=r"pretrain\.expert_options: .*scenarios"):
        FleetPretrainConfig(expert="lookahead_insert", expert_options={"scenarios": 0})
    with pytest.raises(ValueError, match=r"pretrain\.expert_options"):
        FleetPretrainConfig(expert="reinsert", expert_options={"orders": 6})


def test_bc_loss_keeps_a_cloned_actor_closer_to_its_expert_and_needs_data():
    data = record_fleet(SMALL_FLEET, "reinsert", 30, seed=0)

    def drift(bc_coef):
        trainer = MAPPO(
            shuttle_env_factory(SMALL_FLEET), small_config(total_timesteps=2400, actor_lr=3e-3, bc_coef=bc_coef)
        )
        before = trainer.clone(data["obs"], data["masks"], data["actions"], 30, 256, 1e-3)
        trainer.train()
        trainer.close()
        return before - trainer.clone(data["obs"], data["masks"], data["actions"], 0, 1, 1.0)

    assert drift(1.0) < drift(0.0)
    with pytest.raises(ValueError, match="needs demonstrations"):
        MAPPO(shuttle_env_factory(SMALL_FLEET), small_config(bc_coef=0.5)).train()


CONFIGS = sorted((Path(__file__).resolve().parents[1] / "configs").glob("*.yaml"))
TRAINING_CONFIGS = [path for path in CONFIGS if not path.name.startswith("sweep_")]  # sweeps: tests/test_sweep.py


@pytest.mark.parametrize("path", TRAINING_CONFIGS, ids=[p.name for p in TRAINING_CONFIGS])
def test_every_shipped_config_validates(path):
    trainer = load_yaml(path).get("trainer", "gail")
    if trainer == "gail" and importlib.util.find_spec("imitation") is None:
        pytest.skip("a GAIL config: the gail extra is not in this stack (CI's current-releases run)")
    if trainer == "rllib" and not all(importlib.util.find_spec(module) for module in EXTRAS["rllib"]):
        with pytest.raises(MissingExtraError, match="needs the 'rllib' extra"):  # checked in .ci/run's RLlib venv
            check_config(path)
        return
    assert check_config(path) == trainer


def test_config_with_a_misspelt_section_or_bad_value_names_it(tmp_path):
    (tmp_path / "typo.yaml").write_text("trainer: mappo\nenv: {n_shuttles: 2}\npretrian: {expert: nearest}\n")
    with pytest.raises(ValueError, match=r"unknown section.*pretrian"):
        check_config(tmp_path / "typo.yaml")
    (tmp_path / "bad.yaml").write_text("trainer: mappo\nenv: {n_shuttles: 2}\npretrain: {noise: 2}\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: pretrain\.noise"):
        check_config(tmp_path / "bad.yaml")


@pytest.mark.parametrize(
    "trainer, widths, field",
    [
        ("mappo", "[0]", r"mappo\.hidden_sizes"),
        ("mappo", "64", r"mappo\.hidden_sizes"),
        ("mappo", "[32, 1.5]", r"mappo\.hidden_sizes"),
        ("ippo", "[0]", r"ippo\.hidden_sizes"),
        ("ippo", "[64, -1]", r"ippo\.hidden_sizes"),
        ("ippo", "64", r"ippo\.hidden_sizes"),
    ],
)
def test_bad_layer_widths_in_a_config_name_the_field(tmp_path, trainer, widths, field):
    config = f"trainer: {trainer}\nenv: {{n_shuttles: 2}}\n{trainer}: {{hidden_sizes: {widths}}}\n"
    (tmp_path / "widths.yaml").write_text(config)
    with pytest.raises(ValueError, match=rf"widths\.yaml: {field}"):
        check_config(tmp_path / "widths.yaml")
