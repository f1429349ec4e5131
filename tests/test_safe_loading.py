"""No file a user hands to masp runs code when loaded, damaged files get one-line errors, and run folders
keep their work. The crafted files carry a payload that creates a marker file when unpickled."""

from __future__ import annotations

import base64
import csv
import dataclasses
import io
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import cloudpickle
import numpy as np
import pytest
import torch
import yaml
from small_envs import SMALL_FLEET
from stable_baselines3 import PPO

from masp.algos.gail.config import TrainConfig
from masp.algos.gail.demonstrations import load_demonstrations, record_expert, save_demonstrations
from masp.algos.gail.training import train
from masp.algos.mappo import MAPPO, MAPPOConfig, MAPPOPolicy
from masp.algos.mappo import checkpoint as mappo_checkpoint
from masp.algos.mappo.fleet import shuttle_env_factory
from masp.algos.rllib.policy import read_policy, write_policy
from masp.cli import main
from masp.core import checkpoints
from masp.core.checkpoints import load_ppo
from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.eval import episodes_from_seeds, evaluate
from masp.train import train_from_yaml

PAPER = {"preset": "paper", "faithful": True}
GAIL_RUN = {
    "env": PAPER,
    "seed": 0,
    "n_envs": 2,
    "expert": {"policy": "nearest", "n_episodes": 4},
    "stage_defaults": {"learning_rate": 1e-3, "n_steps": 64, "batch_size": 64, "n_epochs": 2},
    "stages": [{"algo": "gail", "timesteps": 128}, {"algo": "ppo", "timesteps": 128}],
    "gail": {"demo_batch_size": 64},
    "policy": {"net_arch": [16]},
    "eval": {"n_episodes": 0},
}
MAPPO_UPDATE = 2 * 10  # env steps per update of the tiny MAPPO config below


class WritesMarker:
    """Unpickling this creates ``path``: the stand-in for the code a crafted file would run."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return open, (self.path, "w")


def pickled_torch(obj) -> bytes:
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return buffer.getvalue()


def rewrite_zip(source: Path, target: Path, replace: dict[str, bytes], drop: tuple[str, ...] = ()) -> Path:
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(target, "w") as dst:
        for name in src.namelist():
            if name not in drop:
                dst.writestr(name, replace.get(name, src.read(name)))
    return target


def sb3_data_with(source: Path, **entries) -> bytes:
    """``source``'s SB3 ``data`` with ``entries`` set to cloudpickled objects, as SB3 stores them."""
    with zipfile.ZipFile(source) as archive:
        data = json.loads(archive.read("data"))
    for key, obj in entries.items():
        blob = base64.b64encode(cloudpickle.dumps(obj)).decode()
        data[key] = {
            **data.get(key, {}),
            ":type:": "<class 'object'>" if key not in data else data[key][":type:"],
            ":serialized:": blob,
        }
    return json.dumps(data).encode()


def evaluate_cli(*args: str, tmp_path: Path) -> int:
    return main(["evaluate", *args, "--episodes", "1", "--out", str(tmp_path / "out"), "--quiet"])


def assert_one_line_cli_error(capsys, *names: str) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("masp evaluate: error:") and "\n" not in err, err
    for name in names:
        assert name in err, err
    return err


# -- fixtures: freshly trained tiny models ------------------------------------------------------


@pytest.fixture(scope="module")
def gail_run(tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("gail") / "run"
    train(TrainConfig.from_dict(GAIL_RUN), run_dir, progress=False)
    return run_dir


def tiny_mappo_config(**overrides) -> MAPPOConfig:
    values = dict(
        total_timesteps=2 * MAPPO_UPDATE,
        n_envs=2,
        n_steps=10,
        n_epochs=1,
        hidden_sizes=(16,),
        critic_input="agent_specific",
        progress_bar=False,
    )
    return MAPPOConfig(**{**values, **overrides})


@pytest.fixture(scope="module")
def mappo_trainer(tmp_path_factory):
    trainer = MAPPO(shuttle_env_factory(SMALL_FLEET), tiny_mappo_config())
    trainer.train()
    trainer.close()
    path = tmp_path_factory.mktemp("mappo") / "mappo.pt"
    trainer.save(path)
    return trainer, path


@pytest.fixture
def env_config(tmp_path) -> Path:
    path = tmp_path / "fleet_env.yaml"
    path.write_text(yaml.safe_dump({"env": SMALL_FLEET}))
    return path


@pytest.fixture
def marker(tmp_path) -> Path:
    return tmp_path / "marker"


def test_the_payload_runs_when_unpickled(marker):
    # What the crafted files below do to a loader that unpickles them (SB3's own, for one).
    cloudpickle.loads(cloudpickle.dumps(WritesMarker(marker)))
    assert marker.exists()


# -- SB3 policy files ---------------------------------------------------------------------------


def test_crafted_policy_zip_with_a_pickled_data_entry_is_refused(gail_run, tmp_path, marker, capsys):
    crafted = rewrite_zip(
        gail_run / "ppo_final.zip",
        tmp_path / "crafted.zip",
        {"data": sb3_data_with(gail_run / "ppo_final.zip", extra=WritesMarker(marker))},
    )
    assert (
        evaluate_cli("--policy", str(crafted), "--env", "preset=paper", "--methods", "nearest", tmp_path=tmp_path) == 2
    )
    assert not marker.exists()
    assert_one_line_cli_error(capsys, str(crafted), "extra", "pickled")
    assert evaluate_cli("--methods", f"ippo:{crafted}", "--env", "preset=paper", tmp_path=tmp_path) == 2
    assert not marker.exists()
    assert_one_line_cli_error(capsys, str(crafted))


def test_payload_in_an_entry_masp_rebuilds_is_never_decoded(gail_run, tmp_path, marker):
    source = gail_run / "ppo_final.zip"
    crafted = rewrite_zip(
        source,
        tmp_path / "crafted.zip",
        {"data": sb3_data_with(source, observation_space=WritesMarker(marker), policy_class=WritesMarker(marker))},
    )
    model = load_ppo(crafted)
    assert not marker.exists()
    obs = np.random.default_rng(0).random((20, 11)).astype(np.float32)
    np.testing.assert_array_equal(
        model.predict(obs, deterministic=True)[0], load_ppo(source).predict(obs, deterministic=True)[0]
    )


def test_crafted_policy_zip_with_a_pickled_state_dict_is_refused(gail_run, tmp_path, marker, capsys):
    crafted = rewrite_zip(
        gail_run / "ppo_final.zip",
        tmp_path / "crafted.zip",
        {"policy.pth": pickled_torch({"weights": WritesMarker(marker)})},
    )
    assert (
        evaluate_cli("--policy", str(crafted), "--env", "preset=paper", "--methods", "nearest", tmp_path=tmp_path) == 2
    )
    assert not marker.exists()
    assert_one_line_cli_error(capsys, "policy.pth", "pickled objects")


def test_legit_policy_zips_load_and_act_as_sb3_loads_them(gail_run):
    env = ShuttleParallelEnv(**PAPER)
    observations = [env.reset(seed=s)[0]["shuttle_0"] for s in range(30)]
    batch = np.stack(observations).astype(np.float32)
    for name in ("stage_0_gail.zip", "ppo_final.zip"):
        ours, sb3 = load_ppo(gail_run / name), PPO.load(gail_run / name, device="cpu")  # sb3: our own file
        for a, b in zip(ours.policy.state_dict().values(), sb3.policy.state_dict().values()):
            assert torch.equal(a, b)
        with torch.no_grad():
            obs = torch.as_tensor(batch)
            assert torch.allclose(
                ours.policy.get_distribution(obs).distribution.probs,
                sb3.policy.get_distribution(obs).distribution.probs,
            )
    final = gail_run / "ppo_final.zip"
    rows = evaluate([f"policy:{final}", f"ippo:{final}"], PAPER, episodes_from_seeds(1, 0), progress=False)
    assert [r["status"] for r in rows] == ["ok", "ok"]


def test_corrupt_or_incomplete_policy_zips_get_one_line_errors(gail_run, tmp_path, capsys):
    source = gail_run / "ppo_final.zip"
    truncated = tmp_path / "truncated.zip"
    truncated.write_bytes(source.read_bytes()[:2000])
    cases = {
        truncated: "not a readable SB3 checkpoint",
        rewrite_zip(source, tmp_path / "no_data.zip", {}, drop=("data",)): "no `data` entry",
        rewrite_zip(source, tmp_path / "no_policy.zip", {}, drop=("policy.pth",)): "no policy.pth",
        rewrite_zip(source, tmp_path / "bad_json.zip", {"data": b"{not json"}): "not a readable SB3 checkpoint",
        rewrite_zip(source, tmp_path / "bad_pth.zip", {"policy.pth": b"garbage"}): "corrupt or truncated",
        tmp_path / "missing.zip": "does not exist",
    }
    for path, problem in cases.items():
        assert evaluate_cli("--policy", str(path), "--methods", "nearest", tmp_path=tmp_path) == 2, path
        assert_one_line_cli_error(capsys, str(path), problem)


# -- MAPPO checkpoints --------------------------------------------------------------------------


def test_crafted_mappo_checkpoint_is_refused(tmp_path, marker, env_config, capsys):
    crafted = tmp_path / "crafted.pt"
    crafted.write_bytes(pickled_torch({"format": "masp-mappo", "version": 2, "actor": WritesMarker(marker)}))
    assert evaluate_cli("--env-config", str(env_config), "--methods", f"mappo:{crafted}", tmp_path=tmp_path) == 2
    assert not marker.exists()
    assert_one_line_cli_error(capsys, str(crafted), "pickled objects", "convert-mappo")


@pytest.mark.parametrize(
    "damage, problem",
    [
        ("truncated", "corrupt or truncated"),
        ("garbage", "corrupt or truncated"),
        ("empty", "corrupt or truncated"),
        ("missing", "does not exist"),
        ("not_a_dict", "not a MAPPO checkpoint"),
    ],
)
def test_corrupt_mappo_checkpoints_get_one_line_errors(mappo_trainer, tmp_path, env_config, damage, problem, capsys):
    _, good = mappo_trainer
    path = tmp_path / f"{damage}.pt"
    content = {
        "truncated": good.read_bytes()[:3000],
        "garbage": b"not a checkpoint",
        "empty": b"",
        "not_a_dict": pickled_torch([1, 2, 3]),
    }
    if damage in content:
        path.write_bytes(content[damage])
    with pytest.raises(ValueError, match=problem) as info:
        MAPPOPolicy.from_checkpoint(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    assert evaluate_cli("--env-config", str(env_config), "--methods", f"mappo:{path}", tmp_path=tmp_path) == 2
    assert_one_line_cli_error(capsys, str(path))


def test_legit_mappo_checkpoint_loads_and_acts_like_the_trainer(mappo_trainer):
    trainer, path = mappo_trainer
    from_file, live = MAPPOPolicy.from_checkpoint(path, deterministic=True), trainer.policy(deterministic=True)
    env = ShuttleParallelEnv(**SMALL_FLEET)
    for seed in range(5):
        observations, infos = env.reset(seed=seed)
        assert from_file.act(observations, infos) == live.act(observations, infos)
    rows = evaluate([f"mappo:{path}"], SMALL_FLEET, episodes_from_seeds(1, 0), progress=False)
    assert [r["status"] for r in rows] == ["ok"]


def legacy_checkpoint(trainer: MAPPO, path: Path, marker: Path) -> Path:
    """A checkpoint as masp wrote them before: numpy arrays and cloudpickled env snapshots."""
    torch.save(
        {
            "config": dataclasses.asdict(trainer.config),
            "spec": dataclasses.asdict(trainer.spec),
            "actor": trainer.actor.state_dict(),
            "critic": trainer.critic.state_dict(),
            "actor_optimizer": trainer.actor_optimizer.state_dict(),
            "critic_optimizer": trainer.critic_optimizer.state_dict(),
            "value_normalizer": trainer.value_normalizer.state_dict(),
            "rng": trainer.rng.get_state(),
            "counters": {
                "global_step": trainer.global_step,
                "n_updates": trainer.n_updates,
                "n_episodes": trainer.n_episodes,
            },
            "envs": [cloudpickle.dumps(WritesMarker(marker))],
            "next": (np.zeros((2, 3)), np.ones((2, 3), bool)),
        },
        path,
    )
    return path


def test_legacy_mappo_checkpoint_is_refused_with_how_to_convert_it(mappo_trainer, tmp_path, marker):
    trainer, _ = mappo_trainer
    old = legacy_checkpoint(trainer, tmp_path / "old.pt", marker)
    with pytest.raises(ValueError, match="convert-mappo") as info:
        MAPPOPolicy.from_checkpoint(old)
    assert "\n" not in str(info.value)
    # The old run's curve beside it goes into the converted checkpoint's records.
    with open(tmp_path / "mappo_curves.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["update", "global_step", "losses/value_loss"])
        writer.writeheader()
        writer.writerows([{"update": u, "global_step": u * MAPPO_UPDATE, "losses/value_loss": 0.5} for u in (1, 2, 3)])
    assert mappo_checkpoint.main(["convert-mappo", str(old), str(tmp_path / "new.pt")]) == 0
    converted = MAPPOPolicy.from_checkpoint(tmp_path / "new.pt", deterministic=True)
    observations, infos = ShuttleParallelEnv(**SMALL_FLEET).reset(seed=1)
    assert converted.act(observations, infos) == trainer.policy(deterministic=True).act(observations, infos)
    resumed = MAPPO(shuttle_env_factory(SMALL_FLEET), tiny_mappo_config())
    resumed.load(tmp_path / "new.pt")
    assert [r["update"] for r in resumed.history] == [1, 2]  # the rows up to the checkpoint's update
    assert not marker.exists()  # the env snapshots are dropped unread


# -- resumes and run folders --------------------------------------------------------------------


def resume_copy(gail_run: Path, tmp_path: Path) -> Path:
    run_dir = tmp_path / "run"
    shutil.copytree(gail_run, run_dir)
    return run_dir


def test_gail_resume_refuses_a_crafted_checkpoint_or_discriminator(gail_run, tmp_path, marker):
    run_dir = resume_copy(gail_run, tmp_path)
    config_before = (run_dir / "config.yaml").read_bytes()
    stage = run_dir / "stage_0_gail.zip"
    original = stage.read_bytes()
    rewrite_zip(
        gail_run / "stage_0_gail.zip",
        stage,
        {"data": sb3_data_with(gail_run / "stage_0_gail.zip", extra=WritesMarker(marker))},
    )
    with pytest.raises(ValueError, match="pickled entries"):
        train(TrainConfig.from_dict(GAIL_RUN), run_dir, resume_from=stage, progress=False)
    stage.write_bytes(original)
    torch.save({"reward_net": WritesMarker(marker)}, run_dir / "stage_0_gail_discriminator.pt")
    with pytest.raises(ValueError, match=r"stage_0_gail_discriminator\.pt holds pickled objects"):
        train(TrainConfig.from_dict(GAIL_RUN), run_dir, resume_from=stage, progress=False)
    assert not marker.exists()
    assert (run_dir / "config.yaml").read_bytes() == config_before  # refused before writing


def test_gail_resume_refuses_a_missing_discriminator(gail_run, tmp_path):
    run_dir = resume_copy(gail_run, tmp_path)
    (run_dir / "stage_0_gail_discriminator.pt").unlink()
    (run_dir / "config.yaml").write_text("the earlier run's config\n")
    with pytest.raises(ValueError, match=r"stage_0_gail_discriminator\.pt is missing"):
        train(TrainConfig.from_dict(GAIL_RUN), run_dir, resume_from=run_dir / "stage_0_gail.zip", progress=False)
    assert (run_dir / "config.yaml").read_text() == "the earlier run's config\n"


def test_a_crafted_demonstration_file_is_refused(tmp_path, marker):
    path = save_demonstrations(tmp_path / "demo", record_expert(PAPER, "nearest", 1, seed=0), {"env": PAPER})
    with np.load(path) as data:
        arrays = dict(data)
    np.savez(path, **{**arrays, "obs": np.array([WritesMarker(marker)], dtype=object)})
    with pytest.raises(ValueError, match="pickled object arrays") as info:
        load_demonstrations(path, PAPER)
    assert not marker.exists() and str(path) in str(info.value)
    config = TrainConfig.from_dict({**GAIL_RUN, "expert": None, "demonstrations": str(path)})
    with pytest.raises(ValueError, match="pickled object arrays"):
        train(config, tmp_path / "run", progress=False)
    assert not marker.exists()


def mappo_yaml(tmp_path: Path, updates: int) -> Path:
    path = tmp_path / f"mappo_{updates}.yaml"
    mappo = {
        **{
            k: v
            for k, v in dataclasses.asdict(tiny_mappo_config()).items()
            if k in ("n_envs", "n_steps", "n_epochs", "critic_input")
        },
        "hidden_sizes": [16],
        "total_timesteps": updates * MAPPO_UPDATE,
        "checkpoint_every": 1,
    }
    path.write_text(yaml.safe_dump({"trainer": "mappo", "env": SMALL_FLEET, "mappo": mappo}))
    return path


def curve_updates(run_dir: Path) -> list[int]:
    with open(run_dir / "mappo_curves.csv", newline="") as f:
        return [int(r["update"]) for r in csv.DictReader(f)]


def test_mappo_run_folder_is_not_overwritten_and_a_resume_keeps_the_whole_curve(tmp_path, marker):
    run_dir = tmp_path / "run"
    train_from_yaml(mappo_yaml(tmp_path, 2), run_dir, progress=False)
    first = (run_dir / "update_000001.pt").read_bytes()
    with pytest.raises(ValueError, match=rf"{run_dir} already holds a MAPPO run \(last\.pt.*--resume {run_dir}/last"):
        train_from_yaml(mappo_yaml(tmp_path, 2), run_dir, progress=False)
    (run_dir / "last.pt").rename(tmp_path / "last.pt")  # a run stopped before its end: only update_*.pt
    with pytest.raises(ValueError, match=r"--resume \S+update_000002\.pt"):
        train_from_yaml(mappo_yaml(tmp_path, 2), run_dir, progress=False)
    (tmp_path / "last.pt").rename(run_dir / "last.pt")
    assert (run_dir / "update_000001.pt").read_bytes() == first
    crafted = tmp_path / "crafted.pt"
    crafted.write_bytes(pickled_torch({"format": "masp-mappo", "actor": WritesMarker(marker)}))
    with pytest.raises(ValueError, match="pickled objects"):
        train_from_yaml(mappo_yaml(tmp_path, 4), run_dir, resume_from=str(crafted), progress=False)
    assert not marker.exists()
    train_from_yaml(mappo_yaml(tmp_path, 4), run_dir, resume_from=str(run_dir / "last.pt"), progress=False)
    assert curve_updates(run_dir) == [1, 2, 3, 4]
    assert (run_dir / "update_000001.pt").read_bytes() == first


def test_ippo_neither_resumes_nor_overwrites_a_run(tmp_path):
    path = tmp_path / "ippo.yaml"
    path.write_text(yaml.safe_dump({"trainer": "ippo", "env": PAPER}))
    with pytest.raises(ValueError, match="IPPO training cannot resume"):
        train_from_yaml(path, tmp_path / "run", resume_from="x.zip", progress=False)
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "ippo_final.zip").write_bytes(b"earlier work")
    with pytest.raises(ValueError, match="already holds an IPPO run"):
        train_from_yaml(path, tmp_path / "run", progress=False)


def test_load_tensors_refuses_pickles_without_running_them(tmp_path, marker):
    path = tmp_path / "x.pt"
    path.write_bytes(pickle.dumps(WritesMarker(marker)))
    with pytest.raises(ValueError):
        checkpoints.load_tensors(path)
    assert not marker.exists()


# -- bounds, formats and unreadable files -----------------------------------------------------------


def torch_blob(path: Path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=True)


def test_a_checkpoint_whose_spec_asks_for_a_huge_network_is_refused_before_it_is_built(mappo_trainer, tmp_path):
    # Each spec below would allocate hundreds of GB: the old loaders tried (and died in the allocator).
    _, good = mappo_trainer
    blob = torch_blob(good)
    huge = tmp_path / "huge_mappo.pt"
    torch.save({**blob, "spec": {**blob["spec"], "obs_dim": 10**10}}, huge)
    with pytest.raises(ValueError, match=r"spec asks for networks of [\d,]+ parameters \(\d+\.\d GiB\), over masp's"):
        MAPPOPolicy.from_checkpoint(huge)
    header = {"obs_dim": 10**6, "n_actions": 4, "hidden_sizes": [10**6], "activation": "relu"}
    folder = tmp_path / "rllib"
    write_policy(folder, {}, header)
    with pytest.raises(ValueError, match=r"policy file .*masp_policy\.pt: its spec asks for networks .* over masp's"):
        read_policy(folder)
    write_policy(folder, {}, {**header, "hidden_sizes": [8] * 65})
    with pytest.raises(ValueError, match="its actor has 65 hidden layers, over masp's limit of 64"):
        read_policy(folder)


def test_an_sb3_zip_whose_spec_asks_for_a_huge_network_is_refused_before_it_is_built(gail_run, tmp_path):
    source = gail_run / "ppo_final.zip"
    with zipfile.ZipFile(source) as archive:
        data = json.loads(archive.read("data"))
    wide = {**data, "policy_kwargs": {**data["policy_kwargs"], "net_arch": [300_000, 300_000]}}
    huge_input = {**data, "observation_space": {**data["observation_space"], "_shape": [2**40]}}
    for name, crafted in (("wide", wide), ("huge_input", huge_input)):
        path = rewrite_zip(source, tmp_path / f"{name}.zip", {"data": json.dumps(crafted).encode()})
        with pytest.raises(ValueError, match=r"spec asks for networks of [\d,]+ parameters .* over masp's limit"):
            load_ppo(path)


@pytest.fixture(scope="module")
def inflating_entry(gail_run, tmp_path_factory) -> Path:
    """A trained model's SB3 zip with its policy.pth replaced by one that inflates to 1.5 GB (of zeros, from
    6.5 MB on disk)."""
    source = gail_run / "ppo_final.zip"
    path = tmp_path_factory.mktemp("bomb") / "bomb.zip"
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as dst:
        for name in src.namelist():
            if name != "policy.pth":
                dst.writestr(name, src.read(name))
        with dst.open("policy.pth", "w", force_zip64=True) as entry:
            for _ in range(90):
                entry.write(bytes(2**24))
    return path


def test_zip_entries_are_bounded_before_they_are_inflated(inflating_entry, tmp_path):
    with pytest.raises(ValueError, match=r"entry 'policy\.pth' inflates to 1\.4 GiB, over masp's limit of 1\.0 GiB"):
        load_ppo(inflating_entry)
    # A torch.save file is a zip too: the same bound holds for MAPPO checkpoints and RLlib policy files.
    with pytest.raises(ValueError, match=r"entry 'policy\.pth' inflates to 1\.4 GiB"):
        MAPPOPolicy.from_checkpoint(inflating_entry)


def test_npz_arrays_are_bounded_before_they_are_inflated(tmp_path, monkeypatch):
    # The real limit (16 GiB, for recorded data sets) lowered, so that a 2 MiB array stands for a bigger one.
    monkeypatch.setattr(checkpoints, "MAX_ARRAYS_BYTES", 2**20, raising=False)
    path = tmp_path / "data.npz"
    np.savez_compressed(path, obs=np.zeros(2**19))
    with pytest.raises(
        ValueError, match=r"data\.npz: its entry 'obs\.npy' inflates to 4\.0 MiB, over masp's limit of 1\.0"
    ):
        checkpoints.load_arrays(path, ("obs",), "demonstration file")


def test_a_model_of_another_kind_is_named_for_what_it_is(gail_run, mappo_trainer, tmp_path):
    _, mappo_file = mappo_trainer
    sb3_file = gail_run / "ppo_final.zip"
    with pytest.raises(
        ValueError,
        match=r"ppo_final\.zip is a Stable-Baselines3 model, not a MAPPO checkpoint; to evaluate it, use policy",
    ):
        MAPPOPolicy.from_checkpoint(sb3_file)
    with pytest.raises(ValueError, match="is a Stable-Baselines3 model, not a masp RLlib policy file"):
        read_policy(sb3_file)
    with pytest.raises(ValueError, match=r"mappo\.pt is a torch\.save file, not a Stable-Baselines3 model; a MAPPO"):
        load_ppo(mappo_file)
    arrays = tmp_path / "arrays.npz"
    np.savez(arrays, obs=np.zeros(3))
    with pytest.raises(ValueError, match=r"arrays\.npz is a zip archive but not a MAPPO checkpoint \(it holds no data"):
        MAPPOPolicy.from_checkpoint(arrays)


def test_a_pickle_is_called_one_and_never_run(tmp_path, marker, mappo_trainer):
    pickled = tmp_path / "pickled.pt"
    pickled.write_bytes(pickle.dumps({"actor": WritesMarker(marker)}))
    with pytest.raises(
        ValueError, match=r"is a plain pickle, not a MAPPO checkpoint: it holds pickled objects, which"
    ) as info:
        MAPPOPolicy.from_checkpoint(pickled)
    assert "convert-mappo" not in str(info.value)  # no masp wrote a plain pickle: there is nothing to convert
    with pytest.raises(ValueError, match=r"holds pickled objects, which masp will not load \(io\.open\)"):
        read_policy(pickled)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"\x80\x04 not a pickle either")
    with pytest.raises(ValueError, match="corrupt or truncated"):
        MAPPOPolicy.from_checkpoint(garbage)
    _, good = mappo_trainer
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[:3000])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        MAPPOPolicy.from_checkpoint(truncated)
    assert not marker.exists()


def test_convert_mappo_runs_nothing_from_the_file(mappo_trainer, gail_run, tmp_path, marker, capsys):
    trainer, current = mappo_trainer
    legacy = legacy_checkpoint(trainer, tmp_path / "old.pt", marker)
    blob = torch.load(legacy, map_location="cpu", weights_only=False)  # the test's own file: only numpy in it
    crafted = tmp_path / "crafted.pt"
    torch.save({**blob, "counters": WritesMarker(marker)}, crafted)  # a legacy file with a payload beside
    cases = {
        crafted: "holds pickled objects other than tensors and plain containers, which masp will not load",
        gail_run / "ppo_final.zip": "is a Stable-Baselines3 model, not a MAPPO checkpoint",
        current: "already a checkpoint of format 'masp-mappo', nothing to convert",
        tmp_path / "missing.pt": "does not exist",
    }
    for path, problem in cases.items():
        with pytest.raises(SystemExit):
            mappo_checkpoint.main(["convert-mappo", str(path), str(tmp_path / "new.pt")])
        err = capsys.readouterr().err.strip()
        assert problem in err and "\n" not in err, err
    assert not marker.exists() and not (tmp_path / "new.pt").exists()
    assert mappo_checkpoint.main(["convert-mappo", str(legacy), str(tmp_path / "new.pt")]) == 0  # numpy arrays rebuilt
    assert not marker.exists()  # its cloudpickled env snapshots dropped undecoded


def test_a_one_shuttle_sb3_model_refuses_a_fleet(gail_run):
    final = gail_run / "ppo_final.zip"
    two = {**PAPER, "n_shuttles": 2}
    with pytest.raises(ValueError, match=r"ppo_final\.zip is a one-shuttle SB3 model, but this env has 2 shuttles"):
        evaluate([f"policy:{final}"], two, episodes_from_seeds(1, 0), progress=False)
    rows = evaluate([f"ippo:{final}"], two, episodes_from_seeds(1, 0), progress=False)  # one policy per shuttle
    assert [r["status"] for r in rows] == ["ok"]
