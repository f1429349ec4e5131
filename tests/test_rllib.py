"""The RLlib trainer's parts that need no Ray: its config section, checked before any Ray work; the one-line
errors of a missing extra, a misplaced --address and a used run folder; and the policy file an RLlib run
exports, which masp evaluate plays as ``rllib:PATH`` without unpickling anything. Training itself:
tests/test_rllib_training.py (the rllib extra)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch

from masp import train
from masp.algos.rllib.config import RLlibConfig
from masp.algos.rllib.policy import POLICY_FILE, RLlibPolicy, mlp, write_policy
from masp.cli import main
from masp.core.checkpoints import PickledObjectsError
from masp.core.episode import play_episode
from masp.core.validation import build_section
from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.eval import episodes_from_seeds, evaluate

ROOT = Path(__file__).resolve().parents[1]
FLEET_N2 = {"task": "fleet_n2"}


def error_line(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"num_env_runners": -1}, "rllib.num_env_runners must be an integer >= 0, got -1"),
        ({"lr": 0}, "rllib.lr must be a finite number > 0, got 0"),
        ({"gamma": 1.5}, "rllib.gamma must be a finite number in [0, 1], got 1.5"),
        ({"hidden_sizes": []}, "rllib.hidden_sizes must be a non-empty list of integers >= 1, got ()"),
        ({"activation": "gelu"}, "rllib.activation must be one of 'relu', 'tanh', got 'gelu'"),
        ({"num_cpus": 0}, "rllib.num_cpus must be None or an integer >= 1, got 0"),
        ({"env_runners": 2}, "unknown rllib option(s): env_runners"),
    ],
)
def test_a_bad_rllib_field_is_named(values, message):
    with pytest.raises(ValueError) as error:
        build_section(RLlibConfig, values, "rllib")
    assert str(error.value) == message


def test_the_shipped_configs_are_checked_before_any_ray_work(monkeypatch, tmp_path):
    monkeypatch.setattr(train, "require", lambda extra, job: None)  # as if the rllib extra were installed
    for name in ("rllib_n2", "rllib_n4"):
        assert train.check_config(ROOT / "configs" / f"{name}.yaml") == "rllib"
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"extends: {ROOT / 'configs' / 'rllib_n2.yaml'}\nrllib:\n  minibatch_size: 0\n")
    with pytest.raises(ValueError, match=r"bad.yaml: rllib.minibatch_size must be an integer >= 1, got 0"):
        train.check_config(bad)
    # a run folder that holds a run is refused, naming the checkpoint to resume from
    run = tmp_path / "run"
    (run / "checkpoint_000004").mkdir(parents=True)
    with pytest.raises(ValueError, match=r"holds an RLlib run .*pass --resume .*checkpoint_000004 to continue it"):
        train.train_from_yaml(ROOT / "configs" / "rllib_n2.yaml", run)


def test_without_the_rllib_extra_masp_train_names_it(capsys, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "tree" else real(name, *a))
    line = error_line(capsys, ["train", "--config", "configs/rllib_n4.yaml"])
    assert "masp train with trainer 'rllib' needs the 'rllib' extra (tree" in line
    assert line.endswith("missing): pip install 'masp[rllib]'")


def test_address_is_refused_for_a_trainer_without_ray(capsys):
    line = error_line(capsys, ["train", "--config", "configs/mappo_n4.yaml", "--address", "auto"])
    assert line == "masp train: error: --address joins a Ray cluster, which only trainer 'rllib' uses (this is 'mappo')"


def random_policy_file(folder: Path, env_options: dict) -> Path:
    """A policy file as an RLlib run writes it, with untrained weights for the env of ``env_options``."""
    env = ShuttleParallelEnv(**env_options)
    agent = env.possible_agents[0]
    obs_dim = env.observation_space(agent)["observation"].shape[0]
    n_actions = int(env.action_space(agent).n)
    header = {"obs_dim": obs_dim, "n_actions": n_actions, "hidden_sizes": [16], "activation": "tanh"}
    return write_policy(folder, mlp(obs_dim, n_actions, (16,), "tanh").state_dict(), header)


def test_the_exported_policy_plays_only_allowed_actions(tmp_path):
    path = random_policy_file(tmp_path, FLEET_N2)
    env = ShuttleParallelEnv(**FLEET_N2)
    for deterministic in (True, False):
        policy = RLlibPolicy.load(tmp_path, deterministic=deterministic)  # the folder names its policy file

        def allowed_only(step):
            for agent, action in step.actions.items():
                assert step.observations[agent]["action_mask"][action], (step.t, agent, action)

        assert play_episode(env, policy, seed=3, on_step=allowed_only).finished
    rows = evaluate([f"rllib:{path}", "nearest"], FLEET_N2, episodes_from_seeds(2, 0), progress=False)
    assert [row["method"] for row in rows] == ["rllib", "rllib", "nearest", "nearest"]


def test_a_policy_file_is_read_without_unpickling_and_checked(tmp_path, capsys):
    (tmp_path / "pickled").mkdir()
    torch.save({"format": "masp-rllib-policy", "actor": np.random.default_rng(0)}, tmp_path / "pickled" / POLICY_FILE)
    with pytest.raises(PickledObjectsError, match="holds pickled objects other than tensors"):
        RLlibPolicy.load(tmp_path / "pickled")
    random_policy_file(tmp_path / "n2", FLEET_N2)
    line = error_line(
        capsys,
        [
            "evaluate",
            "--task",
            "fleet_n4",
            "--methods",
            f"rllib:{tmp_path / 'n2'}",
            "--episodes",
            "1",
            "--quiet",
            "--out",
            str(tmp_path / "out"),
        ],
    )
    assert "the policy was trained on" in line and "evaluate it on its training env" in line
    line = error_line(capsys, ["evaluate", "--methods", f"rllib:{tmp_path}", "--quiet", "--out", str(tmp_path / "o")])
    assert line.endswith(
        f"{tmp_path / POLICY_FILE} does not exist: rllib:PATH names an RLlib run's masp_policy.pt or its folder"
    )
