"""`extends:` in YAML configs: the base is read first and the file is laid over it."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
import yaml

from masp.core import validation
from masp.core.yaml_config import load_yaml, parse_yaml


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_extends_merges_mappings_and_replaces_everything_else(tmp_path):
    write(
        tmp_path / "base.yaml",
        "trainer: mappo\nenv: {n_shuttles: 4, grid_size: 10}\nmappo: {hidden_sizes: [256, 256], seed: 0}\n",
    )
    child = write(tmp_path / "child.yaml", "extends: base.yaml\nenv: {grid_size: 15}\nmappo: {hidden_sizes: [512]}\n")
    assert load_yaml(child) == {
        "trainer": "mappo",
        "env": {"n_shuttles": 4, "grid_size": 15},
        "mappo": {"hidden_sizes": [512], "seed": 0},
    }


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


# The configs in configs/ and what each extends (None: it starts from nothing). A config that varies another
# extends it and states only what differs; one that cannot (it would inherit keys it must not have) names
# its env's task. A new config needs an entry here.
ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
BASES = {
    "paper.yaml": None,
    "paper_quick.yaml": "paper.yaml",
    "corrected_full.yaml": None,
    "corrected_stop.yaml": None,
    "corrected_stop_seed1.yaml": "corrected_stop.yaml",
    "mappo_n4.yaml": None,
    "mappo_n2.yaml": "mappo_n4.yaml",
    "mappo_n8.yaml": "mappo_n4.yaml",
    "mappo_n4_seed1.yaml": "mappo_n4.yaml",
    "mappo_n4_wide.yaml": "mappo_n4.yaml",
    "mappo_n4_batched.yaml": "mappo_n4.yaml",
    "mappo_n4_short.yaml": "mappo_n4_batched.yaml",
    "mappo_n4_turn.yaml": None,
    "mappo_n4_scratch.yaml": None,
    "ippo_n4.yaml": None,
    "ippo_n4_turn.yaml": "ippo_n4.yaml",
    "rllib_n4.yaml": None,
    "rllib_n2.yaml": "rllib_n4.yaml",
    "adp_fleet_n4.yaml": None,
    "adp_fleet_n4_seed1.yaml": "adp_fleet_n4.yaml",
    "adp_fleet_n8.yaml": "adp_fleet_n4.yaml",
    "adp_fleet_n8_seed1.yaml": "adp_fleet_n8.yaml",
    "adp_corrected.yaml": "adp_fleet_n4.yaml",
    "adp_corrected_seed1.yaml": "adp_corrected.yaml",
}


def config_names() -> list[str]:
    """The training configs (a sweep config names its training config as `base`: tests/test_sweep.py)."""
    return sorted(p.relative_to(CONFIGS).as_posix() for p in CONFIGS.rglob("*.yaml") if not p.name.startswith("sweep_"))


def raw(name: str) -> dict:
    return parse_yaml((CONFIGS / name).read_text(encoding="utf-8"))


def test_every_config_names_its_base():
    assert config_names() == sorted(BASES)
    for name, base in BASES.items():
        named = raw(name).get("extends")
        resolved = None if named is None else ((CONFIGS / name).parent / named).resolve()
        assert resolved == (None if base is None else (CONFIGS / base).resolve()), name


def repeated(own: dict, base: dict, prefix: str = "") -> list[str]:
    """The keys of ``own`` whose value is the one ``base`` already has (mappings compared key by key)."""
    found = []
    for key, value in own.items():
        if key == "extends" or key not in base:
            continue
        if isinstance(value, dict) and isinstance(base[key], dict):
            found += repeated(value, base[key], f"{prefix}{key}.")
        elif value == base[key] and type(value) is type(base[key]):
            found.append(prefix + key)
    return found


@pytest.mark.parametrize("name", sorted(n for n, b in BASES.items() if b))
def test_a_config_does_not_repeat_its_base(name):
    assert repeated(raw(name), load_yaml(CONFIGS / BASES[name])) == []


def header(name: str) -> list[str]:
    lines = (CONFIGS / name).read_text(encoding="utf-8").splitlines()
    return lines[: next(i for i, line in enumerate(lines) if not line.startswith("#"))]


@pytest.mark.parametrize("name", sorted(BASES))
def test_a_config_starts_with_a_short_header_and_holds_no_notebook(name):
    """What it trains and where, how to run it and how long it takes, where its results are: in at most 6
    lines. The history of experiments lives in docs/experiments.md, not in comments."""
    lines = header(name)
    assert 3 <= len(lines) <= 6, f"{name}: a header of {len(lines)} lines"
    text = " ".join(line.lstrip("# ") for line in lines)
    assert f"configs/{name}" in text and "Run:" in text, f"{name}: the header says how to run it"
    assert "minutes" in text or "not timed" in text, f"{name}: the header says how long it takes"
    sections = re.findall(r'docs/experiments\.md, "([^"]+)"', text)
    pages = set(re.findall(r"docs/([\w-]+\.md)", text)) - {"experiments.md"}
    assert sections or pages, f"{name}: the header names its section of docs/experiments.md, or its docs page"
    assert all((ROOT / "docs" / page).is_file() for page in pages), f"{name}: no such docs page"
    headings = {
        line.lstrip("#").strip()
        for line in (ROOT / "docs" / "experiments.md").read_text().splitlines()
        if line.startswith("#")
    }
    assert set(sections) <= headings, f"{name}: no such section in docs/experiments.md"
    body = (CONFIGS / name).read_text(encoding="utf-8").splitlines()[len(lines) :]
    assert [line for line in body if line.lstrip().startswith("#")] == [], f"{name}: comments past the header"


def test_the_derived_configs_differ_from_their_base_where_they_say():
    n4, n2, n8 = (load_yaml(CONFIGS / f"mappo_n{n}.yaml") for n in (4, 2, 8))
    assert (n4["env"], n2["env"], n8["env"]) == ({"task": "fleet_n4"}, {"task": "fleet_n2"}, {"task": "fleet_n8"})
    assert (n2["pretrain"], n2["mappo"]) == (n4["pretrain"], n4["mappo"])
    assert n8["mappo"] == n4["mappo"]
    paper, quick = load_yaml(CONFIGS / "paper.yaml"), load_yaml(CONFIGS / "paper_quick.yaml")
    assert {k: v for k, v in quick.items() if k != "stages"} == {k: v for k, v in paper.items() if k != "stages"}
    assert [s["ent_coef"] for s in quick["stages"]] == [s["ent_coef"] for s in paper["stages"]]
    assert sum(s["timesteps"] for s in quick["stages"]) == 327_680


def billion_laughs(levels: int = 9) -> str:
    """The alias bomb: each level lists the one before nine times, 9**levels strings once expanded."""
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]" for k in range(1, levels)]
    return "\n".join(lines) + "\nenv: {scenario: *a" + str(levels - 1) + "}\n"


def test_an_alias_bomb_is_refused_in_one_line_before_anything_walks_it(tmp_path):
    path = write(tmp_path / "bomb.yaml", billion_laughs())
    started = time.perf_counter()
    with pytest.raises(ValueError) as error:
        load_yaml(path)
    assert time.perf_counter() - started < 5
    message = str(error.value)
    assert message.startswith(f"{path}: more than 1000000 values with its aliases expanded") and "\n" not in message
    with pytest.raises(yaml.YAMLError, match="a recursive alias"):
        parse_yaml("a: &a [1, *a]\n")
    assert parse_yaml("base: &b {x: 1}\nuse: *b\n") == {"base": {"x": 1}, "use": {"x": 1}}  # plain aliases still work


def test_a_duplicate_key_is_refused_naming_the_key_and_the_file(tmp_path):
    path = write(tmp_path / "twice.yaml", "mappo:\n  actor_lr: 1.0e-3\n  n_envs: 8\n  actor_lr: 5.0e-4\n")
    with pytest.raises(ValueError) as error:
        load_yaml(path)
    assert str(error.value) == f"{path}: duplicate key 'actor_lr' (line 4)"
    with pytest.raises(yaml.YAMLError, match="duplicate key 1"):
        parse_yaml("{1: a, 01: b}")  # the same key once read, however written
    # a merge key's entries may be overridden: that is what it is for
    assert parse_yaml("b: &b {x: 1, y: 2}\nc: {<<: *b, x: 3}\n")["c"] == {"x": 3, "y": 2}


def test_an_extends_chain_is_at_most_32_files_deep(tmp_path):
    for k in range(2000):
        write(tmp_path / f"c{k}.yaml", f"extends: c{k + 1}.yaml\n" if k < 1999 else "env: {}\n")
    with pytest.raises(ValueError) as error:
        load_yaml(tmp_path / "c0.yaml")
    assert str(error.value).endswith(
        "extends c32.yaml would read more than 32 files (masp's limit on files one extends: chain reads)"
    )
    assert load_yaml(tmp_path / "c1968.yaml") == {"env": {}}  # 32 files: the deepest chain read


def test_a_config_file_too_big_to_read_whole_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "huge.yaml"
    with path.open("wb") as file:
        file.truncate(validation.FILE_BYTES.value + 1)  # sparse: no disk used
    with pytest.raises(ValueError, match=r"huge\.yaml holds 67108865 bytes, more than masp's limit of 67108864"):
        load_yaml(path)


def test_nesting_deeper_than_the_reader_follows_is_one_line():
    with pytest.raises(yaml.YAMLError, match="nested deeper than the reader can follow"):
        parse_yaml("[" * 5000 + "]" * 5000)
