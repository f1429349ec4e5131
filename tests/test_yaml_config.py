"""`extends:` in YAML configs: the base is read first and the file is laid over it."""

from __future__ import annotations

from pathlib import Path

import pytest

from masp.yaml_config import load_yaml


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_extends_merges_mappings_and_replaces_everything_else(tmp_path):
    write(tmp_path / "base.yaml", "trainer: mappo\nenv: {n_shuttles: 4, grid_size: 10}\n"
                                  "mappo: {hidden_sizes: [256, 256], seed: 0}\n")
    child = write(tmp_path / "child.yaml", "extends: base.yaml\nenv: {grid_size: 15}\n"
                                           "mappo: {hidden_sizes: [512]}\n")
    assert load_yaml(child) == {"trainer": "mappo", "env": {"n_shuttles": 4, "grid_size": 15},
                                "mappo": {"hidden_sizes": [512], "seed": 0}}


def test_extends_chains_relative_to_each_file(tmp_path):
    write(tmp_path / "a.yaml", "env: {n_shuttles: 2, capacity: 4}\n")
    write(tmp_path / "sub" / "b.yaml", "extends: ../a.yaml\nenv: {capacity: 6}\n")
    c = write(tmp_path / "sub" / "c.yaml", "extends: b.yaml\nenv: {n_shuttles: 8}\n")
    assert load_yaml(c) == {"env": {"n_shuttles": 8, "capacity": 6}}


def test_extends_errors_name_the_problem(tmp_path):
    missing = write(tmp_path / "missing.yaml", "extends: nowhere.yaml\n")
    with pytest.raises(ValueError, match=r"nowhere\.yaml does not exist \(extended by .*missing\.yaml\)"):
        load_yaml(missing)
    write(tmp_path / "x.yaml", "extends: y.yaml\n")
    y = write(tmp_path / "y.yaml", "extends: x.yaml\n")
    with pytest.raises(ValueError, match=r"makes a cycle \(.*y\.yaml -> .*x\.yaml -> .*y\.yaml\)"):
        load_yaml(y)
    itself = write(tmp_path / "self.yaml", "extends: self.yaml\n")
    with pytest.raises(ValueError, match="makes a cycle"):
        load_yaml(itself)
    several = write(tmp_path / "several.yaml", "extends: [x.yaml, y.yaml]\n")
    with pytest.raises(ValueError, match="extends must name one YAML file"):
        load_yaml(several)


def test_the_wide_n4_config_is_mappo_n4_with_a_bigger_actor():
    configs = Path(__file__).resolve().parents[1] / "configs"
    base, wide = load_yaml(configs / "mappo_n4.yaml"), load_yaml(configs / "mappo_n4_wide.yaml")
    assert wide["env"] == base["env"]
    assert wide["mappo"] == {**base["mappo"], "hidden_sizes": [512, 512, 512], "actor_agent_id": True}
    assert wide["pretrain"] == {**base["pretrain"], "epochs": 20, "dagger_epochs": 8}
