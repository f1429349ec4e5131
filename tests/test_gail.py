"""Tests for masp.algos.gail: GAIL learns toward the expert, PPO continues from it, stage settings,
seeds, resume, and clear errors. Runs are tiny (a few thousand steps) to stay well under two minutes."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch as th
import yaml

from masp.algos.gail.config import TrainConfig
from masp.algos.gail.demonstrations import load_demonstrations, record_expert, rollout_policy, save_demonstrations
from masp.algos.gail.model import (
    action_probabilities,
    build_model,
    discriminator_reward,
    load_discriminator,
    load_model,
    probe_observations,
)
from masp.algos.gail.training import pad_to_horizon, train
from masp.algos.gail.wrappers import make_venv
from masp.algos.sb3.policy import LearnedPolicy
from masp.envs import ShuttleGymEnv

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
PAPER = {"preset": "paper", "faithful": True}


def tiny_config(**overrides) -> TrainConfig:
    data = {
        "env": PAPER,
        "seed": 0,
        "n_envs": 2,
        "expert": {"policy": "nearest", "n_episodes": 8},
        "stage_defaults": {"learning_rate": 1e-3, "n_steps": 128, "batch_size": 128, "n_epochs": 4},
        "stages": [{"algo": "gail", "timesteps": 512}, {"algo": "ppo", "timesteps": 512}],
        "gail": {"demo_batch_size": 128, "disc_learning_rate": 1e-3},
        "eval": {"n_episodes": 0},
    }
    data.update(overrides)
    return TrainConfig.from_dict(data)


def weights(path: Path) -> list[th.Tensor]:
    return [p.detach().clone() for p in load_model(path).policy.parameters()]


# -- one GAIL -> PPO run, shared by several tests ---------------------------------------------

MAIN = {
    "env": PAPER,
    "seed": 0,
    "n_envs": 4,
    "expert": {"policy": "nearest", "n_episodes": 30},
    "stage_defaults": {"n_steps": 256, "batch_size": 256, "n_epochs": 10, "gamma": 0.99},
    "stages": [
        {"algo": "gail", "timesteps": 16384, "learning_rate": 1e-3, "ent_coef": 0.0},
        {
            "algo": "ppo",
            "timesteps": 2048,
            "learning_rate": 2e-4,
            "ent_coef": 0.05,
            "n_steps": 128,
            "batch_size": 64,
            "n_epochs": 3,
            "clip_range": 0.1,
            "gamma": 0.95,
        },
    ],
    "gail": {"demo_batch_size": 256, "disc_learning_rate": 1e-3},
    "eval": {"n_episodes": 2},
}


@pytest.fixture(scope="module")
def main_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("main_run")
    config = TrainConfig.from_dict(MAIN)
    final = train(config, run_dir, progress=False)
    return config, run_dir, final


def test_gail_moves_the_policy_toward_the_expert(main_run):
    config, run_dir, _ = main_run
    held_out = record_expert(PAPER, "nearest", 10, seed=555)  # seeds the demonstrations did not use
    obs = np.concatenate([t.obs[:-1] for t in held_out])
    acts = np.concatenate([t.acts for t in held_out])
    initial = build_model(config, make_venv(config, [0.0], for_gail=False))  # the same seed: the start weights
    gail = load_model(run_dir / "stage_0_gail.zip")

    def agreement(model):  # mean probability of the expert's action
        return action_probabilities(model, obs)[np.arange(len(acts)), acts].mean()

    assert agreement(initial) == pytest.approx(1 / 3, abs=0.03)
    assert agreement(gail) > agreement(initial) + 0.05

    disc = load_discriminator(run_dir / "stage_0_gail_discriminator.pt", config)
    untrained = rollout_policy(PAPER, LearnedPolicy(initial, deterministic=False), 2, seed=777)
    gen_obs = np.concatenate([t.obs[:-1] for t in untrained])
    gen_acts = np.concatenate([t.acts for t in untrained])
    assert discriminator_reward(disc, obs, acts).mean() > discriminator_reward(disc, gen_obs, gen_acts).mean()


def test_ppo_stage_starts_from_the_gail_weights(main_run):
    config, run_dir, _ = main_run
    progress = json.loads((run_dir / "progress.json").read_text())
    gail_record, ppo_record = progress["stages"]
    probe = probe_observations(config)
    from_checkpoint = action_probabilities(load_model(run_dir / gail_record["checkpoint"]), probe)
    # Recorded at the end of the PPO stage's first rollout, right before its first update.
    np.testing.assert_allclose(ppo_record["probe_before_first_update"], from_checkpoint, atol=1e-6)
    np.testing.assert_allclose(gail_record["probe_end"], from_checkpoint, atol=1e-6)
    assert not np.allclose(ppo_record["probe_end"], from_checkpoint, atol=1e-4)  # and PPO did update


def test_stage_hyperparameters_take_effect(main_run):
    config, run_dir, _ = main_run
    progress = json.loads((run_dir / "progress.json").read_text())
    for record, stage in zip(progress["stages"], config.stages):
        eff = record["effective"]
        assert eff["learning_rate"] == pytest.approx(stage.learning_rate)  # the optimizer's, after the updates
        assert eff["n_steps"] == stage.n_steps  # the rollout buffer was rebuilt
        assert record["steps_per_rollout"] == [stage.n_steps * config.n_envs]
        for key in ("ent_coef", "clip_range", "batch_size", "n_epochs", "gamma"):
            assert eff[key] == pytest.approx(getattr(stage, key)), key
    # SB3's own log of the PPO stage says the same.
    with open(run_dir / "tensorboard" / "stage_1_ppo" / "progress.csv") as f:
        logged = [r for r in csv.DictReader(f) if r["train/learning_rate"]]  # rows written after an update
    assert logged and all(float(r["train/learning_rate"]) == pytest.approx(2e-4) for r in logged)
    assert all(float(r["train/clip_range"]) == pytest.approx(0.1) for r in logged)


def test_run_writes_checkpoints_logs_curves_and_evaluation(main_run):
    _, run_dir, final = main_run
    assert final == run_dir / "ppo_final.zip" and final.exists()
    for name in (
        "stage_0_gail.zip",
        "stage_0_gail_discriminator.pt",
        "stage_1_ppo.zip",
        "curves.png",
        "config.yaml",
        "demonstrations.npz",
        "demonstrations.json",
    ):
        assert (run_dir / name).exists(), name
    assert list((run_dir / "tensorboard" / "stage_0_gail").rglob("events.out.tfevents.*"))
    assert list((run_dir / "tensorboard" / "stage_1_ppo").glob("events.out.tfevents.*"))
    with open(run_dir / "curves.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["algo"] for r in rows] == ["gail"] * 16 + ["ppo"] * 4
    assert any(float(r["episodes"]) > 0 and float(r["ep_length"]) > 0 for r in rows)
    evaluation = json.loads((run_dir / "eval.json").read_text())
    assert evaluation["policy"]["episodes"] == 2 and evaluation["expert"]["served"] == 6


def test_learned_policy_drives_the_env_and_checks_its_spaces(main_run):
    _, _, final = main_run
    policy = LearnedPolicy.load(final)
    masked = ShuttleGymEnv(preset="paper", faithful=True, action_masks=True)  # dict observations
    (traj,) = rollout_policy({}, policy, 1, seed=0, env=masked)
    assert traj.obs.shape[1] == 11 and len(traj.acts) > 0
    with pytest.raises(ValueError, match=r"observations of size 11 and 3 actions.*size 80 and 4 actions"):
        policy.reset(ShuttleGymEnv(observation="full", stay_action=True).parallel, 0)
    with pytest.raises(ValueError, match="does not exist"):
        LearnedPolicy.load(final.with_name("missing.zip"))


# -- seeds and resume -------------------------------------------------------------------------


def test_same_config_and_seed_give_the_same_weights(tmp_path):
    a = train(tiny_config(), tmp_path / "a", progress=False)
    b = train(tiny_config(), tmp_path / "b", progress=False)
    c = train(tiny_config(seed=1), tmp_path / "c", progress=False)
    assert all(th.equal(x, y) for x, y in zip(weights(a), weights(b)))
    assert not all(th.equal(x, y) for x, y in zip(weights(a), weights(c)))


def test_resume_from_a_stage_checkpoint_matches_an_uninterrupted_run(tmp_path):
    stages = [
        {"algo": "gail", "timesteps": 512},
        {"algo": "gail", "timesteps": 256, "ent_coef": 0.01},
        {"algo": "ppo", "timesteps": 512, "n_steps": 64},
    ]
    config = tiny_config(stages=stages)
    full = train(config, tmp_path / "full", progress=False)
    resumed = train(config, tmp_path / "resumed", resume_from=tmp_path / "full" / "stage_0_gail.zip", progress=False)
    assert all(th.equal(x, y) for x, y in zip(weights(full), weights(resumed)))
    progress = json.loads((tmp_path / "resumed" / "progress.json").read_text())
    assert [s["index"] for s in progress["stages"]] == [0, 1, 2]
    # In place, from the last GAIL stage: the PPO stage is re-run and its curve rows replaced.
    again = train(config, tmp_path / "full", resume_from=tmp_path / "full" / "stage_1_gail.zip", progress=False)
    assert all(th.equal(x, y) for x, y in zip(weights(full), weights(again)))
    with open(tmp_path / "full" / "curves.csv") as f:
        assert [r["stage"] for r in csv.DictReader(f)].count("2") == 512 // (64 * 2)


def test_fixed_horizon_gail_pads_the_expert_and_runs(tmp_path):
    trajs = record_expert(PAPER, "nearest", 2, seed=0)
    padded = pad_to_horizon(trajs, 100, 3, np.random.default_rng(0))
    assert all(len(t.acts) == 100 and len(t.obs) == 101 for t in padded)
    steps = len(trajs[0].acts)
    np.testing.assert_array_equal(padded[0].obs[steps:], np.repeat(trajs[0].obs[-1:], 101 - steps, axis=0))
    cut = pad_to_horizon(trajs, 10, 3, np.random.default_rng(0))
    np.testing.assert_array_equal(cut[0].acts, trajs[0].acts[:10])
    # imitation raises if generator episodes had different lengths; with the absorbing state they do not.
    config = tiny_config(
        gail={"demo_batch_size": 128, "fixed_horizon": True, "horizon": 100},
        stages=[{"algo": "gail", "timesteps": 512}],
    )
    assert train(config, tmp_path / "fixed", progress=False).exists()


# -- configs and errors -----------------------------------------------------------------------


def test_paper_config_is_table_1():
    config = TrainConfig.from_yaml(CONFIGS / "paper.yaml")
    table_1 = [
        ("gail", 200_000, 0.02),
        ("gail", 200_000, 0.01),
        ("gail", 400_000, 0.001),
        ("ppo", 200_000, 0.02),
        ("ppo", 200_000, 0.01),
        ("ppo", 400_000, 0.001),
    ]
    assert [(s.algo, s.timesteps, s.ent_coef) for s in config.stages] == table_1
    assert all(
        (s.learning_rate, s.n_steps, s.batch_size, s.clip_range) == (1e-4, 1024, 4096, 0.2) for s in config.stages
    )
    assert config.n_envs == 8 and config.expert.n_episodes == 125 and config.env == PAPER
    quick = TrainConfig.from_yaml(CONFIGS / "paper_quick.yaml")
    assert [s.ent_coef for s in quick.stages] == [s.ent_coef for s in config.stages]
    assert [s.algo for s in quick.stages] == [s.algo for s in config.stages]
    assert all(
        (s.learning_rate, s.n_steps, s.batch_size, s.clip_range) == (1e-4, 1024, 4096, 0.2) for s in quick.stages
    )
    assert sum(s.timesteps for s in quick.stages) <= 400_000  # the README's few-minute main job
    corrected = TrainConfig.from_yaml(CONFIGS / "corrected_full.yaml")
    assert corrected.env == {"task": "corrected"}  # its settings: tests/test_tasks.py
    assert corrected.expert.policy == "reinsert" and [s.algo for s in corrected.stages] == ["bc", "dagger"]


def test_config_errors_name_the_problem(tmp_path):
    unknown = r"stages\.1\.algo must be one of 'bc', 'dagger', 'gail', 'ppo', got 'sac'"
    with pytest.raises(ValueError, match=unknown):
        tiny_config(stages=[{"algo": "gail", "timesteps": 10}, {"algo": "sac", "timesteps": 10}])
    with pytest.raises(ValueError, match=r"unknown stages\.0 option\(s\): learning_rat"):
        tiny_config(stages=[{"algo": "ppo", "timesteps": 10, "learning_rat": 1e-3}])
    with pytest.raises(ValueError, match=r"stages\.0\.timesteps must be an integer >= 1, got 0"):
        tiny_config(stages=[{"algo": "ppo", "timesteps": 0}])
    with pytest.raises(ValueError, match=r"unknown shuttle env option.*observaton"):
        tiny_config(env={"observaton": "full"})
    with pytest.raises(ValueError, match="exactly one of `expert`"):
        tiny_config(expert=None)
    (tmp_path / "bad.yaml").write_text("stages: [\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        TrainConfig.from_yaml(tmp_path / "bad.yaml")


@pytest.mark.parametrize(
    "section, key, widths",
    [
        ("policy", "net_arch", [0]),
        ("policy", "net_arch", [64, -1]),
        ("policy", "net_arch", [64.0]),
        ("policy", "net_arch", ["64"]),
        ("gail", "reward_hidden_sizes", [32, 0]),
    ],
)
def test_layer_widths_must_be_integers_of_at_least_one(section, key, widths):
    with pytest.raises(ValueError, match=rf"{section}\.{key} must be a non-empty list of integers >= 1, got "):
        tiny_config(**{section: {key: widths}})


def test_demonstrations_with_the_wrong_observation_size_are_refused(tmp_path):
    full = {"observation": "full", "guidance": "off", "stay_action": True}
    save_demonstrations(tmp_path / "full_demo", record_expert(full, "dispatch", 1, seed=0), {"env": full})
    config = tiny_config(expert=None, demonstrations=str(tmp_path / "full_demo.npz"))
    with pytest.raises(ValueError, match="observations of size 80, but the target env observes 11"):
        train(config, tmp_path / "run", progress=False)


def test_resume_refuses_a_checkpoint_from_another_env_or_config(tmp_path):
    train(tiny_config(), tmp_path / "paper", progress=False)
    checkpoint = tmp_path / "paper" / "stage_0_gail.zip"
    other_env = tiny_config(
        env={"observation": "full", "guidance": "off", "stay_action": True},
        expert={"policy": "dispatch", "n_episodes": 2},
    )
    with pytest.raises(ValueError, match="another `env`"):
        train(other_env, tmp_path / "other", resume_from=checkpoint, progress=False)
    changed = tiny_config(stages=[{"algo": "gail", "timesteps": 1024}, {"algo": "ppo", "timesteps": 512}])
    with pytest.raises(ValueError, match="stage 0 differs"):
        train(changed, tmp_path / "other", resume_from=checkpoint, progress=False)
    with pytest.raises(ValueError, match="must be a stage_"):
        train(tiny_config(), tmp_path / "other", resume_from=tmp_path / "paper" / "ppo_final.zip", progress=False)
    with pytest.raises(ValueError, match="already holds a run"):
        train(tiny_config(), tmp_path / "paper", progress=False)  # would overwrite its checkpoints
    saved = yaml.safe_load((tmp_path / "paper" / "config.yaml").read_text())
    assert saved["stages"][0]["learning_rate"] == 1e-3


def test_behaviour_cloning_stage_fits_the_expert_then_ppo_continues_from_it(tmp_path):
    config = tiny_config(
        expert={"policy": "nearest", "n_episodes": 20, "noise": 0.2},
        stages=[
            {"algo": "bc", "timesteps": 1, "n_epochs": 30, "batch_size": 256, "learning_rate": 3e-3},
            {"algo": "ppo", "timesteps": 256},
        ],
    )
    train(config, tmp_path, progress=False)
    progress = json.loads((tmp_path / "progress.json").read_text())
    bc, ppo = progress["stages"]
    assert bc["algo"] == "bc" and bc["action_agreement"] > 0.6  # chance is 1/3
    # the PPO stage starts from the cloned weights: same action probabilities before its first update
    np.testing.assert_allclose(ppo["probe_before_first_update"], bc["probe_end"], atol=1e-6)
    demos_meta = json.loads((tmp_path / "demonstrations.json").read_text())
    assert demos_meta["noise"] == 0.2


def test_dagger_stage_grows_the_data_with_expert_labels_and_resumes_from_its_own_data(tmp_path):
    dagger = {
        "algo": "dagger",
        "n_epochs": 5,
        "batch_size": 256,
        "learning_rate": 3e-3,
        "dagger_rounds": 2,
        "dagger_episodes": 3,
    }
    stages = [{"algo": "bc", "n_epochs": 20, "batch_size": 256, "learning_rate": 3e-3}, dagger]
    config = tiny_config(expert={"policy": "nearest", "n_episodes": 10}, stages=stages)
    train(config, tmp_path / "run", progress=False)
    bc, stage = json.loads((tmp_path / "run" / "progress.json").read_text())["stages"]
    first, second = stage["rounds"]
    assert bc["transitions"] < first["transitions"] < second["transitions"] == stage["transitions"]
    assert stage["action_agreement"] > 0.6  # chance is 1/3
    data, metadata = load_demonstrations(tmp_path / "run" / "stage_1_dagger_demonstrations.npz", PAPER)
    assert len(data) == 10 + 2 * 3 and metadata["dagger_stage"] == 1
    # a further DAgger stage, resumed from the first one's checkpoint, starts from its grown data set
    longer = tiny_config(expert={"policy": "nearest", "n_episodes": 10}, stages=[*stages, dagger])
    train(longer, tmp_path / "run", resume_from=tmp_path / "run" / "stage_1_dagger.zip", progress=False)
    resumed = json.loads((tmp_path / "run" / "progress.json").read_text())["stages"][2]
    assert resumed["rounds"][0]["transitions"] > stage["transitions"]
    with pytest.raises(ValueError, match="DAgger stage needs `expert`"):
        tiny_config(expert=None, demonstrations=str(tmp_path / "run" / "demonstrations.npz"), stages=[dagger])
    with pytest.raises(ValueError, match="a ppo stage needs `timesteps`"):
        tiny_config(stages=[{"algo": "ppo"}])


def test_noisy_expert_rollouts_store_the_experts_actions():
    from masp.algos.gail.demonstrations import record_expert

    clean = record_expert(PAPER, "guided", 3, seed=5)
    noisy = record_expert(PAPER, "guided", 3, seed=5, noise=0.5)
    assert [len(t.acts) for t in clean] != [len(t.acts) for t in noisy]  # the executed actions differ
    with pytest.raises(ValueError, match="noise"):
        record_expert(PAPER, "guided", 1, seed=5, noise=1.5)
