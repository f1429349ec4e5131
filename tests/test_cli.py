"""The command line: what a user typed is what runs, bad input is one line naming it, checked before any
work, and a results folder is one run's, never a mix of two."""

import argparse
import importlib.util
import json

import pytest

from masp.cli import env_kwargs_from_args, main
from masp.core.outputs import MARKER, mark_output
from masp.eval import report, runner

# commands whose extras CI's current-releases run leaves out (imitation pins the old stack; Ray is not installed)
NEEDS_GAIL = pytest.mark.skipif(importlib.util.find_spec("imitation") is None, reason="needs the gail extra")
NEEDS_RAY = pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="needs the ray extra")


def env_args(*items: str, config: str | None = None) -> argparse.Namespace:
    return argparse.Namespace(env=list(items), env_config=config, task=None)


def error_of(capsys, argv: list[str]) -> str:
    """Run the CLI on bad input: exit code 2 and one error line, the last on stderr (argparse's usage lines
    may come before it), no traceback."""
    with pytest.raises(SystemExit) as exit_info:
        raise SystemExit(main(argv))
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"masp {argv[0]}: error: "), err
    return line


def test_command_line_values_are_read_as_typed():
    kwargs = env_kwargs_from_args(
        env_args("grid_size=010", "poisson_rate=1e-1", "faithful=true", "demand=on", "start_cells=[[1, 2]]")
    )
    assert kwargs == {"grid_size": 10, "poisson_rate": 0.1, "faithful": True, "demand": "on", "start_cells": [[1, 2]]}


def test_env_config_takes_a_training_configs_env_section_through_extends(tmp_path):
    base = tmp_path / "base.yaml"
    base.write_text("env:\n  n_shuttles: 4\n  grid_size: 010\n")
    child = tmp_path / "train.yaml"
    child.write_text("extends: base.yaml\ntrainer: mappo\nenv:\n  capacity: 3\nmappo:\n  total_timesteps: 10\n")
    assert env_kwargs_from_args(env_args(config=str(child))) == {"n_shuttles": 4, "grid_size": 10, "capacity": 3}


def test_shipped_training_config_works_as_env_config():
    kwargs = env_kwargs_from_args(env_args(config="configs/mappo_n4.yaml"))
    assert kwargs == {"task": "fleet_n4"}


def test_the_task_comes_first_and_the_env_config_and_env_options_override_it():
    args = env_args("capacity=2", config="configs/mappo_n4_turn.yaml")
    args.task = "fleet_n8"
    assert env_kwargs_from_args(args) == {"task": "fleet_n4", "action_mode": "turn", "capacity": 2}
    args = env_args("capacity=2")
    args.task = "fleet_n8"
    assert env_kwargs_from_args(args) == {"task": "fleet_n8", "capacity": 2}


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "does not exist"),
        ("- 1\n- 2\n", "expected a mapping"),
        ("env: [1, 2]\n", "env section must be a mapping"),
        (b"\x89PNG\r\n\x1a\n\xff\xfe", "not a text file"),
        ("env: {grid_size: [1,\n", "not valid YAML"),
    ],
)
def test_bad_env_config_files_are_named(tmp_path, capsys, content, message):
    path = tmp_path / "env.yaml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    line = error_of(capsys, ["evaluate", "--env-config", str(path), "--out", str(tmp_path / "out")])
    assert message in line and str(path) in line


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--episodes", "0"], "--episodes: must be at least 1"),
        (["--episodes", "-1"], "--episodes: must be at least 1"),
        (["--workers", "0"], "--workers: must be at least 1"),
        (["--workers", "-2"], "--workers: must be at least 1"),
        (["--seed", "-5"], "--seed: must be at least 0"),
        (["--methods", ""], "--methods names no method"),
        (["--methods", " , "], "--methods names no method"),
        (["--methods", "nearest:foo=bar"], "method 'nearest' takes no argument"),
        (["--methods", "nearest,magic"], "unknown method 'magic'"),
        (["--methods", "mappo"], "needs a model path"),
        (["--methods", "nearest", "--baseline", "dispatch"], "--baseline 'dispatch' is not among"),
        (["--methods", "nearest", "--subject", "guided"], "--subject 'guided' is not among"),
        (["--scenarios", "paper", "--episodes", "5"], "--episodes does not apply to --scenarios paper"),
        (["--scenarios", "paper", "--seed", "5"], "--seed does not apply to --scenarios paper"),
        (["--episodes", "100000000"], "--episodes: must be at most 1000000 (masp's limit on episodes one evaluation"),
        (["--workers", "100000"], "--workers: must be at most 1024 (masp's limit on processes or Ray actors"),
        (["--seed", str(2**32)], "--seed: must be at most 4294967295 (masp's limit on seeds"),
        (["--methods", "guided", "--env", "guidance=off"], "guidance='off'"),
        (["--methods", "exact_bound", "--env", "n_shuttles=2"], "exact_bound solves single-shuttle"),
        (["--env", "grid_size"], "--env takes KEY=VALUE"),
        (["--env", "grid_size=[1,"], "--env grid_size=[1,: cannot read the value"),
    ],
)
def test_bad_evaluate_arguments_fail_before_any_episode(tmp_path, capsys, monkeypatch, argv, message):
    played = []
    monkeypatch.setattr("masp.eval.runner.run_chunk", lambda *a, **k: played.append(a) or [])
    line = error_of(capsys, ["evaluate", "--quiet", "--out", str(tmp_path / "out"), *argv])
    assert message in line
    assert not played and not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["reproduce", "--episodes", "100000000"],
        ["reproduce", "--workers", "5000"],
        ["play", "--episodes", "100000000"],
        ["render", "--seed", str(2**32)],
    ],
)
def test_every_count_on_the_command_line_is_bounded_by_name(capsys, monkeypatch, argv):
    monkeypatch.setattr("masp.cli.require", lambda *a: pytest.fail("the command started"))
    line = error_of(capsys, argv)
    assert f"argument {argv[1]}: must be at " in line


def test_an_output_that_cannot_be_written_is_refused_before_any_episode(tmp_path, capsys, monkeypatch):
    played = []
    monkeypatch.setattr("masp.eval.runner.run_chunk", lambda *a, **k: played.append(a) or [])
    a_file = tmp_path / "results.txt"
    a_file.write_text("not a folder")
    line = error_of(capsys, ["evaluate", "--methods", "nearest", "--episodes", "1", "--quiet", "--out", str(a_file)])
    assert "is a file" in line
    line = error_of(
        capsys, ["evaluate", "--methods", "nearest", "--episodes", "1", "--quiet", "--out", str(a_file / "sub")]
    )
    assert "is a file" in line
    assert not played and a_file.read_text() == "not a folder"


def run_evaluate(out, *extra: str) -> int:
    return main(
        [
            "evaluate",
            "--methods",
            "nearest,dispatch",
            "--episodes",
            "3",
            "--seed",
            "7",
            "--quiet",
            "--out",
            str(out),
            *extra,
        ]
    )


def test_a_failure_while_writing_leaves_the_previous_results_whole(tmp_path, monkeypatch):
    out = tmp_path / "results"
    assert run_evaluate(out) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken_box_plots(df, folder):
        raise ValueError("disk full")

    monkeypatch.setattr(report, "box_plots", broken_box_plots)  # fails after episodes.csv was written
    assert main(["evaluate", "--methods", "nearest", "--episodes", "2", "--quiet", "--out", str(out)]) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["results"]  # no staging folder left behind


def test_a_new_run_replaces_the_folder_whole(tmp_path):
    out = tmp_path / "results"
    mark_output(out, "masp evaluate")  # a folder an earlier run wrote
    (out / "stale_table.md").write_text("from an older run")
    assert run_evaluate(out) == 0
    assert not (out / "stale_table.md").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["meta"]["episodes"] == 3 and set(summary["methods"]) == {"nearest", "dispatch"}


def test_a_folder_of_someone_elses_files_is_refused_before_any_episode_unless_forced(tmp_path, capsys, monkeypatch):
    out = tmp_path / "results"
    out.mkdir()
    (out / "notes.txt").write_text("my own work")
    played = []
    real_chunk = runner.run_chunk
    monkeypatch.setattr(runner, "run_chunk", lambda *a, **k: played.append(a) or real_chunk(*a, **k))
    line = error_of(capsys, ["evaluate", "--methods", "nearest", "--episodes", "1", "--quiet", "--out", str(out)])
    assert line.endswith(f"{out} holds files masp did not write; pass --force to replace it")
    assert not played and [p.name for p in out.iterdir()] == ["notes.txt"]
    assert run_evaluate(out, "--force") == 0
    assert played and not (out / "notes.txt").exists() and (out / "summary.json").is_file()


@pytest.mark.parametrize(
    ("argv", "work"),
    [
        (["train", "--config", "configs/mappo_n4.yaml", "--run-dir"], ["masp.train.train_mappo"]),
        pytest.param(
            ["train", "--config", "configs/paper_quick.yaml", "--run-dir"],
            ["masp.algos.gail.training.train"],
            marks=NEEDS_GAIL,
        ),
        pytest.param(
            ["sweep", "--config", "configs/sweep_smoke.yaml", "--out"],
            ["masp.sweep.run._resumable", "masp.sweep.run._start_ray"],
            marks=NEEDS_RAY,
        ),
        pytest.param(["reproduce", "--quick", "--out"], ["masp.algos.gail.training.train"], marks=NEEDS_GAIL),
    ],
)
@pytest.mark.parametrize("a_file", [False, True])
def test_every_command_that_replaces_a_folder_refuses_one_of_someone_elses_files_before_its_work(
    tmp_path, capsys, monkeypatch, argv, work, a_file
):
    mine = tmp_path / "mine"
    if a_file:
        mine.write_text("my own work")
    else:
        mine.mkdir()
        (mine / "notes.txt").write_text("my own work")
    for where in work:
        monkeypatch.setattr(where, lambda *a, **k: pytest.fail("the work started"))
    line = error_of(capsys, [*argv, str(mine)])
    if a_file:
        assert line.endswith(f"output folder {mine} is a file") and mine.read_text() == "my own work"
    else:
        assert line.endswith(f"{mine} holds files masp did not write; pass --force to replace it")
        assert [p.name for p in mine.iterdir()] == ["notes.txt"]


@NEEDS_RAY
def test_a_new_sweep_never_writes_its_experiment_among_someone_elses_files(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    experiment = tmp_path / "runs" / "sweeps" / "sweep_smoke"  # the smoke sweep's storage_path and name
    experiment.mkdir(parents=True)
    (experiment / "notes.txt").write_text("my own work")
    monkeypatch.setattr("masp.sweep.run._start_ray", lambda *a, **k: pytest.fail("the sweep started"))
    line = error_of(capsys, ["sweep", "--config", "configs/sweep_smoke.yaml", "--out", "out"])
    assert line.endswith(
        f"{experiment} holds files masp did not write: give this sweep another name or storage_path in its config"
    )
    assert [p.name for p in experiment.iterdir()] == ["notes.txt"]


def test_train_force_replaces_the_run_dir_and_a_resume_continues_in_its_own(tmp_path, monkeypatch):
    run = tmp_path / "run"
    run.mkdir()
    (run / "notes.txt").write_text("my own work")
    (run / "last.pt").write_bytes(b"an earlier run")
    trained = []
    monkeypatch.setattr("masp.train.train_mappo", lambda data, run_dir, resume, progress: trained.append(resume))
    assert main(["train", "--config", "configs/mappo_n4.yaml", "--run-dir", str(run), "--force", "--quiet"]) == 0
    assert trained == [None] and [p.name for p in run.iterdir()] == [MARKER]
    (run / "last.pt").write_bytes(b"this run")
    (run / MARKER).unlink()  # a run folder of an older masp: resuming in it still works
    resume = ["--resume", str(run / "last.pt"), "--quiet"]
    assert main(["train", "--config", "configs/mappo_n4.yaml", "--run-dir", str(run), *resume]) == 0
    assert trained == [None, str(run / "last.pt")] and (run / "last.pt").read_bytes() == b"this run"


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("a_folder", "a_folder is a folder; name the demonstration file to write"),
        ("human.json", "--out must be a demonstration file ending in '.npz' or no suffix, got"),
        ("human.NPZ", "--out must be a demonstration file ending in '.npz' or no suffix, got"),  # not human.NPZ.npz
        ("a_file/human.npz", "a_file is a file"),
    ],
)
@NEEDS_GAIL  # masp play records demonstrations for GAIL
def test_play_checks_its_output_before_the_human_plays(tmp_path, capsys, monkeypatch, name, message):
    (tmp_path / "a_folder").mkdir()
    (tmp_path / "a_file").write_text("x")
    monkeypatch.setattr("builtins.input", lambda *a: pytest.fail("the human was asked to play"))
    line = error_of(capsys, ["play", "--out", str(tmp_path / name)])
    assert message in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "a_folder"]


def test_render_checks_its_output_before_the_episode(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("masp.envs.shuttle.viewer.record_episode", lambda *a, **k: pytest.fail("it played"))
    for name in ("episode.png", "episode"):
        line = error_of(capsys, ["render", "--method", "nearest", "--out", str(tmp_path / name)])
        assert line.endswith(f"--out must be a GIF file ending in '.gif', got {str(tmp_path / name)!r}")
    assert not list(tmp_path.iterdir())


def test_render_creates_the_folder_it_writes_into(tmp_path, capsys):
    target = tmp_path / "new" / "folder" / "episode.gif"
    assert main(["render", "--method", "nearest", "--seed", "1", "--out", str(target)]) == 0
    assert target.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    assert error_of(capsys, ["render", "--method", "nearest", "--out", str(tmp_path)]).endswith(
        "is a folder; name the GIF file to write"
    )


def hide_modules(monkeypatch, *hidden: str) -> None:
    """Make ``masp.core.extras.require`` see these modules as not installed."""
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name in hidden else real(name, *a))


@pytest.mark.parametrize(
    ("hidden", "argv", "message"),
    [
        (
            "pandas",
            ["evaluate", "--methods", "nearest"],
            "masp evaluate needs the 'eval' extra (pandas missing): pip install 'masp[eval]'",
        ),
        ("ortools", ["evaluate", "--methods", "nearest,offline_darp"], "method offline_darp needs the 'darp' extra"),
        ("ortools", ["evaluate", "--methods", "rolling_ortools"], "rolling_ortools needs the 'darp' extra"),
        ("torch", ["evaluate", "--methods", "mappo:x.pt"], "method mappo needs the 'learn' extra (torch missing)"),
        ("PIL", ["render", "--method", "nearest"], "masp render needs the 'render' extra (PIL missing)"),
        ("imitation", ["train", "--config", "configs/paper_quick.yaml"], "trainer 'gail' needs the 'gail' extra"),
        ("torch", ["train", "--config", "configs/mappo_n4.yaml"], "masp train needs the 'learn' extra"),
        ("imitation", ["reproduce", "--quick"], "masp reproduce needs the 'gail' extra"),
    ],
)
def test_a_missing_extra_is_named_with_its_install_command(tmp_path, capsys, monkeypatch, hidden, argv, message):
    hide_modules(monkeypatch, hidden)
    line = error_of(capsys, [*argv, "--out", str(tmp_path / "out")] if argv[0] != "train" else argv)
    assert message in line
    assert not (tmp_path / "out").exists()


def test_version_and_help_with_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == "masp 0.1.0"
    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert (
        "episode i uses seed SEED + i (default: a --task's table seed, else 0)" in help_text
        and "(default: results/evaluate)" in help_text
    )
