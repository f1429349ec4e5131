"""What the installed package holds: every subpackage, the shipped data and configs, configs by name."""

import re
import tomllib
from pathlib import Path

from masp.core.yaml_config import config_path, load_yaml

ROOT = Path(__file__).resolve().parents[1]


def test_the_package_list_names_every_package_under_masp():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "masp").rglob("__init__.py")}
    assert found | {"masp.configs"} == listed


def test_shipped_configs_resolve_by_name_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no configs/ folder here
    assert config_path("paper_quick") == ROOT / "configs" / "paper_quick.yaml"
    assert config_path("configs/mappo_n4.yaml") == ROOT / "configs" / "mappo_n4.yaml"
    assert load_yaml("mappo_n4")["env"]["task"] == "fleet_n4"
    assert load_yaml("mappo_n2") == load_yaml(ROOT / "configs" / "mappo_n2.yaml")  # extends: resolves there too


def test_a_file_in_the_working_folder_wins_over_a_shipped_config(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper_quick.yaml").write_text("seed: 7\n")
    assert load_yaml("paper_quick.yaml") == {"seed": 7}
    assert config_path("no_such_config") == Path("no_such_config")  # left for load_yaml to report


def test_the_torchrl_extra_keeps_the_cpu_torch_installed_before_it():
    """A torchrl that asks for a newer torch than the CPU build installed first makes pip fetch the CUDA build:
    the extra is bounded to the release CI runs beside torch 2.13.0, and the README gives the order."""
    from packaging.requirements import Requirement

    (requirement,) = map(
        Requirement, tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]["torchrl"]
    )
    ci = (ROOT / ".ci" / "run").read_text()
    assert "pip install -q torch==2.13.0" in ci
    ci_version = re.search(r"torchrl==([\d.]+)", ci)[1]
    assert requirement.name == "torchrl" and requirement.specifier.contains(ci_version)
    assert not requirement.specifier.contains("0.16.0"), "no upper bound: a later torchrl may ask for a newer torch"
    assert 'pip install torch==2.13.0 && pip install -e ".[torchrl]"' in (ROOT / "README.md").read_text()
