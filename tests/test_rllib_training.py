"""RLlib's multi-agent PPO on a 2-shuttle fleet, end to end: ``masp train`` a few thousand env steps,
resume from a checkpoint, ``masp evaluate`` the policy it exported, and the same run joining a two-node
cluster with ``--address``. Needs the rllib extra, which cannot
sit beside the README's test venv (gail pins gymnasium 0.29): ``pytest -m rllib``, run by .ci/run step 4."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from masp.cli import main

pytestmark = pytest.mark.rllib  # the default run leaves these out (pyproject's addopts)

ROOT = Path(__file__).resolve().parents[1]


def small_config(folder: Path, total: int) -> Path:
    """configs/rllib_n2.yaml at a few thousand env steps: iterations of 500 on one env runner (of 4 env copies)."""
    path = folder / "rllib_small.yaml"
    path.write_text(
        f"extends: {ROOT / 'configs' / 'rllib_n2.yaml'}\n"
        "rllib:\n"
        f"  total_timesteps: {total}\n"
        "  num_env_runners: 1\n"
        "  num_cpus: 2\n"
        "  train_batch_size: 500\n"
        "  minibatch_size: 500\n"
        "  num_epochs: 2\n"
        "  checkpoint_every: 2\n"
    )
    return path


def test_train_resume_and_evaluate_a_2_shuttle_fleet(tmp_path, capsys):
    run = tmp_path / "run"
    config = small_config(tmp_path, 2000)
    assert main(["train", "--config", str(config), "--run-dir", str(run), "--quiet"]) == 0
    assert {p.name for p in run.glob("checkpoint_*")} == {"checkpoint_000002", "checkpoint_000004", "checkpoint_final"}
    assert (run / "masp_policy.pt").is_file() and (run / "checkpoint_000002" / "masp_policy.pt").is_file()

    # resume from the iteration-2 checkpoint with a larger budget: iterations and env steps go on from it
    config = small_config(tmp_path, 3000)
    resume = ["--resume", str(run / "checkpoint_000002"), "--quiet"]
    assert main(["train", "--config", str(config), "--run-dir", str(run), *resume]) == 0
    with open(run / "rllib_curves.csv", newline="") as handle:
        records = list(csv.DictReader(handle))
    assert [int(r["iteration"]) for r in records] == [1, 2, 3, 4, 5, 6]
    assert [int(r["env_steps"]) for r in records] == [500, 1000, 1500, 2000, 2500, 3000]
    # the env's W+IV reaches RLlib's results (an iteration in which no episode ended has none)
    reported = [float(r["mean_service"]) for r in records if r["mean_service"]]
    assert reported and np.isfinite(reported).all()

    capsys.readouterr()
    out = tmp_path / "eval"
    argv = ["evaluate", "--env-config", str(config), "--methods", f"rllib:{run},nearest", "--episodes", "3"]
    assert main([*argv, "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())["methods"]
    assert summary["rllib"]["episodes"] == 3 and summary["nearest"]["episodes"] == 3
    assert "rllib" in capsys.readouterr().out.split()  # a row of the printed table


def test_address_joins_a_running_cluster(tmp_path):
    """Two nodes of one core each (Ray's local test cluster) and 2 env runners: --address joins it, the
    config's num_cpus is left to the cluster, and the run writes its checkpoints and policy as at home."""
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    cluster.add_node(num_cpus=1)
    config = small_config(tmp_path, 1000)
    config.write_text(config.read_text().replace("num_env_runners: 1", "num_env_runners: 2"))
    run = tmp_path / "run"
    try:
        argv = ["train", "--config", str(config), "--run-dir", str(run), "--address", cluster.address, "--quiet"]
        assert main(argv) == 0
    finally:
        cluster.shutdown()
    assert (run / "masp_policy.pt").is_file() and (run / "checkpoint_000002" / "masp_policy.pt").is_file()


def test_the_module_masks_actions_and_its_critic_reads_the_state():
    from ray.rllib.core.columns import Columns
    from ray.rllib.models.torch.torch_distributions import TorchCategorical

    from masp.algos.rllib.module import SharedMaskedModule
    from masp.algos.rllib.trainer import ShuttleFleetEnv

    env = ShuttleFleetEnv({"task": "fleet_n2"})
    observations, _ = env.reset(seed=0)
    agent = sorted(observations)[0]
    space = env.observation_space[agent]
    assert set(space.spaces) == {"observation", "action_mask", "state"}
    assert np.array_equal(observations[agent]["state"], env.par_env.state())
    module = SharedMaskedModule(
        observation_space=space,
        action_space=env.action_space[agent],
        model_config={"hidden_sizes": [16], "activation": "relu"},
    )
    batch = {key: torch.as_tensor(np.stack([observations[agent][key]] * 500)) for key in space.spaces}
    batch["action_mask"][:] = 0
    batch["action_mask"][:, -2:] = 1  # only the last two actions allowed
    logits = module.forward_exploration({Columns.OBS: batch})[Columns.ACTION_DIST_INPUTS]
    sampled = TorchCategorical(logits=logits).sample()
    assert set(sampled.tolist()) <= {logits.shape[-1] - 2, logits.shape[-1] - 1}
    values = module.compute_values({Columns.OBS: batch})
    assert values.shape == (500,)
    batch["state"] = torch.zeros_like(batch["state"])
    assert not torch.equal(values, module.compute_values({Columns.OBS: batch}))  # the critic sees the state
