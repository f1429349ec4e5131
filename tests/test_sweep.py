"""masp sweep: configs checked before any Ray work, the shipped smoke sweep on a local Ray instance, killed part
way and resumed without rerunning a finished trial, its gathered numbers, and a trial's numbers equal to its
config trained and evaluated alone."""

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from masp.cli import main
from masp.sweep import run as sweep_run
from masp.sweep.config import load_sweep, param_space
from masp.sweep.results import gather, write_results
from masp.sweep.run import run_sweep
from masp.train import train_from_yaml

ROOT = Path(__file__).resolve().parents[1]
SWEEP = [sys.executable, "-m", "masp.cli", "sweep", "--config", "configs/sweep_smoke.yaml", "--out", "out"]
EXPERIMENT = Path("runs/sweeps/sweep_smoke")  # the smoke sweep's storage_path and name, from its working folder


def finished_trials(experiment: Path) -> set[str]:
    """The trials Tune's latest saved experiment state records as finished."""
    states = sorted(experiment.glob("experiment_state-*.json"))
    try:
        saved = json.loads(states[-1].read_text()) if states else {"trial_data": []}
    except json.JSONDecodeError:  # being written
        return set()
    trials = (json.loads(state) for state, _ in saved["trial_data"])
    return {f"trial_{trial['trial_id']}" for trial in trials if trial["status"] == "TERMINATED"}


def reports(trial: Path) -> list[dict]:
    """Everything the trial has reported to Tune, one dict per report."""
    return [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]


def reported_finished_trials(experiment: Path) -> set[str]:
    """The finished trials whose report has reached their result.json too (Tune saves the two apart, so on a
    busy machine a trial can be recorded as finished a moment before its report is on disk)."""
    return {
        trial
        for trial in finished_trials(experiment)
        if (experiment / trial / "result.json").is_file() and reports(experiment / trial)
    }


@pytest.fixture(scope="module")
def resumed_sweep(tmp_path_factory):
    """The smoke sweep killed (SIGKILL, Ray and all) once a trial has finished, then run again to its end. Yields
    its folder, the trials finished before the kill and what each of them had reported."""
    folder = tmp_path_factory.mktemp("sweep")
    with open(folder / "killed.log", "w") as log:
        killed = subprocess.Popen(SWEEP, cwd=folder, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        deadline = time.monotonic() + 240
        while (
            not reported_finished_trials(folder / EXPERIMENT) and killed.poll() is None and time.monotonic() < deadline
        ):
            time.sleep(0.5)
        os.killpg(killed.pid, signal.SIGKILL)
        killed.wait()
    finished = reported_finished_trials(folder / EXPERIMENT)
    assert finished, (folder / "killed.log").read_text()[-3000:]
    assert len(finished) < 4, "every trial finished before the kill: nothing was left to resume"
    assert not (folder / "out").exists()  # results are written once, complete
    before = {trial: reports(folder / EXPERIMENT / trial) for trial in finished}
    resumed = subprocess.run(
        SWEEP, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300
    )
    assert resumed.returncode == 0, resumed.stdout[-3000:]
    return SimpleNamespace(folder=folder, finished=finished, before=before, log=resumed.stdout)


def test_a_killed_sweep_resumes_without_rerunning_its_finished_trials(resumed_sweep):
    assert "Restoring the run from the latest experiment state" in resumed_sweep.log
    rows = {row["trial"]: row for row in json.loads((resumed_sweep.folder / "out/results.json").read_text())["trials"]}
    assert len(rows) == 4 and all(row["status"] == "ok" for row in rows.values())
    for trial in resumed_sweep.finished:
        folder = resumed_sweep.folder / EXPERIMENT / trial
        assert reports(folder) == resumed_sweep.before[trial]  # reported once, before the kill
        assert [p.name for p in folder.glob("checkpoint_*")] == ["checkpoint_000000"]
        assert rows[trial]["training_started"] == resumed_sweep.before[trial][0]["training_started"]


def test_the_sweep_gathers_one_row_per_trial_and_plots_the_metric(resumed_sweep):
    out = resumed_sweep.folder / "out"
    with open(out / "results.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 4
    assert sorted((float(r["mappo.actor_lr"]), int(r["seed"])) for r in rows) == [
        (1e-4, 0),
        (1e-4, 1),
        (1e-3, 0),
        (1e-3, 1),
    ]
    for row in rows:
        assert 0 <= float(row["served_rate"]) <= 1 and float(row["dispatch.served_rate"]) == 1.0
        assert float(row["train_seconds"]) > 0 and row["error"] == ""
        assert (Path(row["model_folder"]) / "mappo_final.pt").is_file()
    with open(out / "settings.csv") as handle:
        settings = list(csv.DictReader(handle))
    assert [int(s["seeds"]) for s in settings] == [2, 2]
    for setting in settings:
        trials = [float(r["mean_service"]) for r in rows if r["mappo.actor_lr"] == setting["mappo.actor_lr"]]
        low, mean, high = (
            float(setting[k]) for k in ("mean_service_ci95_low", "mean_service", "mean_service_ci95_high")
        )
        assert mean == pytest.approx(sum(trials) / 2) and low <= min(trials) and high >= max(trials)
    summary = json.loads((out / "results.json").read_text())
    assert summary["best"]["mean_service"] == min(float(r["mean_service"]) for r in rows)
    assert (out / "mean_service.png").stat().st_size > 10_000


def test_a_trials_numbers_equal_its_config_trained_and_evaluated_alone(resumed_sweep, tmp_path, capsys):
    trials = json.loads((resumed_sweep.folder / "out/results.json").read_text())["trials"]
    trial = max(trials, key=lambda row: row["training_started"])  # one that ran after the kill
    config = Path(trial["model_folder"]) / "config.yaml"
    final = train_from_yaml(config, tmp_path / "run", progress=False)
    methods = f"learned=mappo:{final},dispatch"
    command = ["evaluate", "--env-config", str(config), "--methods", methods, "--episodes", "2", "--seed", "1000000"]
    assert main([*command, "--quiet", "--out", str(tmp_path / "evaluation")]) == 0
    alone = json.loads((tmp_path / "evaluation/summary.json").read_text())["methods"]
    names = ("mean_service", "mean_wait", "mean_in_vehicle", "end_time", "distance")
    for label, prefix in (("learned", ""), ("dispatch", "dispatch.")):
        swept = [trial[f"{prefix}{name}"] for name in names] + [trial[f"{prefix}served_rate"]]
        expected = [alone[label][name]["mean"] for name in names] + [alone[label]["served_rate"]]
        assert swept == pytest.approx(expected, rel=0, abs=0, nan_ok=True)  # equal, NaN where both have none


def test_a_sweep_of_another_config_is_not_resumed_into_its_folder(resumed_sweep, monkeypatch):
    monkeypatch.chdir(resumed_sweep.folder)
    changed = resumed_sweep.folder / "changed.yaml"
    changed.write_text((ROOT / "configs/sweep_smoke.yaml").read_text() + "name: sweep_smoke\n")
    changed.write_text(changed.read_text().replace("seeds: [0, 1]", "seeds: [0, 1, 2]"))
    with pytest.raises(ValueError, match="holds another sweep"):
        run_sweep(changed, "out2")  # refused before Ray starts
    assert not (resumed_sweep.folder / "out2").exists()


SMOKE = (ROOT / "configs/sweep_smoke.yaml").read_text()


def test_the_docs_show_the_smoke_sweep_as_shipped():
    from masp.core.yaml_config import load_yaml, parse_yaml

    shown = re.search(r"```yaml\n(base: mappo_n2\n.*?)```", (ROOT / "docs/sweeps.md").read_text(), re.DOTALL)
    assert parse_yaml(shown.group(1)) == load_yaml(ROOT / "configs/sweep_smoke.yaml")


@pytest.mark.parametrize(
    ("change", "error"),
    [
        ({"gird": {}}, "unknown sweep option(s): gird"),
        ({"base": None}, "base must be a training config's name or path, or a list of them, got None"),
        ({"grid": {"mappo.actor_lr": 1.0e-3}}, "grid.mappo.actor_lr must be a non-empty list of values, got 0.001"),
        ({"grid": {"mappo.actor_lr": [-1.0]}}, "mappo.actor_lr must be a finite number > 0, got -1.0"),
        ({"grid": {"mappo.actor_lrr": [1.0]}}, "unknown mappo option(s): actor_lrr"),
        ({"grid": {"mappo.seed": [1, 2]}}, "grid.mappo.seed must be left out: seeds: [...] sets the training seed"),
        ({"grid": {"trainer": ["mappo", "rllib"]}}, "trainer must be one of 'gail', 'mappo', 'ippo', got 'rllib'"),
        ({"overrides": {"mappo.seed": 3}}, "overrides.mappo.seed must be left out: seeds: [...] sets the training"),
        ({"search": {"mappo.ent_coef": {"loguniform": [0, 1]}}}, "search.mappo.ent_coef.loguniform must be"),
        ({"search": {"mappo.ent_coef": {"normal": [0, 1]}}}, "search.mappo.ent_coef must be one of {choice: ..."),
        ({"seeds": []}, "seeds must be a non-empty list of integers, got []"),
        ({"seeds": [0, 2**32]}, "seeds.1 must be an integer in [0, 4294967295] (masp's limit on seeds"),
        (
            {"grid": {"mappo.n_epochs": list(range(1, 101)), "mappo.n_steps": list(range(1, 201))}},
            "make 40000 trials, more than 10000 (masp's limit on trials of one sweep",
        ),
        ({"metric": "return"}, "metric must be one of 'mean_service', "),
        ({"evaluation": {"episodes": 0}}, "evaluation.episodes must be an integer >= 1, got 0"),
        ({"evaluation": {"methods": ["nearest", "nearest"]}}, "evaluation.methods must be distinct methods"),
        ({"resources_per_trial": {"cpu": 0}}, "resources_per_trial.cpu must be a finite number > 0, got 0"),
        ({"evaluation": {"methods": ["exact_bound"]}}, "evaluation.methods: exact_bound solves single-shuttle"),
    ],
)
def test_a_bad_sweep_config_is_one_line_naming_the_field(change, error, tmp_path):
    import yaml

    data = {**yaml.safe_load(SMOKE), **change}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError) as raised:
        load_sweep(path)
    assert error in str(raised.value) and "\n" not in str(raised.value)


def test_a_search_and_several_bases_make_tunes_space_and_every_trial_config(tmp_path):
    path = tmp_path / "search.yaml"
    path.write_text(
        SMOKE.replace("base: mappo_n2", "base: [mappo_n2, mappo_n4]")
        + "search:\n  mappo.ent_coef: {loguniform: [1.0e-4, 1.0e-2]}\n  mappo.n_epochs: {randint: [1, 4]}\n"
    )
    sweep, plan = load_sweep(path)
    assert sweep.fields == ["base", "mappo.actor_lr", "mappo.ent_coef", "mappo.n_epochs", "seed"]
    space = param_space(sweep)
    assert space["base"] == {"grid_search": ["mappo_n2", "mappo_n4"]}
    assert space["mappo.ent_coef"].lower == 1.0e-4 and space["mappo.n_epochs"].upper == 4
    data = plan.trial_config({"base": "mappo_n4", "mappo.actor_lr": 1e-3, "mappo.ent_coef": 0.5, "seed": 7})
    assert (data["mappo"]["actor_lr"], data["mappo"]["ent_coef"], data["mappo"]["seed"]) == (1e-3, 0.5, 7)
    assert data["pretrain"] is None and data["mappo"]["total_timesteps"] == 500  # the overrides


def test_a_failed_trial_is_reported_with_its_error_and_left_out_of_the_means(tmp_path):
    sweep, _ = load_sweep(ROOT / "configs/sweep_smoke.yaml")

    def result(trial, lr, seed, service=None, error=None):
        metrics = {"mean_service": service, "training_started": 1.0} if service is not None else None
        return SimpleNamespace(
            path=f"/storage/{trial}",
            config={"mappo.actor_lr": lr, "seed": seed},
            metrics=metrics,
            error=error,
            checkpoint=None,
        )

    grid = [
        result("trial_a", 1e-4, 0, 10.0),
        result("trial_b", 1e-4, 1, 14.0),
        result("trial_c", 1e-3, 0, error=RuntimeError("Traceback (most recent call last):\n  ...\nValueError: boom")),
        result("trial_d", 1e-3, 1, 30.0),
    ]
    rows = gather(grid, sweep)
    summary = write_results(rows, sweep, tmp_path)
    assert [(row["trial"], row["status"]) for row in summary["failed"]] == [("trial_c", "error")]
    assert summary["failed"][0]["error"] == "ValueError: boom"
    assert [(s["mappo.actor_lr"], s["seeds"], s["mean_service"]) for s in summary["settings"]] == [
        (1e-4, 2, 12.0),
        (1e-3, 1, 30.0),
    ]
    assert summary["best"]["trial"] == "trial_a" and (tmp_path / "mean_service.png").is_file()


def test_the_cli_names_failed_trials_and_exits_1(monkeypatch, capsys):
    failed = {"trial": "trial_c", "error": "ValueError: boom"}
    summary = {"sweep": "sweep_smoke", "metric": "mean_service", "trials": [{}, failed], "failed": [failed]}
    monkeypatch.setattr(sweep_run, "run_sweep", lambda config, out, address, force: summary)
    assert main(["sweep", "--config", "configs/sweep_smoke.yaml"]) == 1
    captured = capsys.readouterr()
    assert "trial trial_c failed: ValueError: boom" in captured.err
    assert "1 of 2 trials failed: run the same command again to retry them" in captured.out


def test_without_ray_the_sweep_says_which_extra_to_install(monkeypatch, capsys):
    import importlib.util

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else find_spec(name, *a))
    assert main(["sweep", "--config", "configs/sweep_smoke.yaml"]) == 2
    assert "masp sweep needs the 'ray' extra (ray missing): pip install 'masp[ray]'" in capsys.readouterr().err


@pytest.mark.slow
def test_an_uninterrupted_sweep_gets_the_resumed_sweeps_numbers(resumed_sweep, tmp_path):
    done = subprocess.run(SWEEP, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:]

    def numbers(folder: Path) -> dict:
        trials = json.loads((folder / "out/results.json").read_text())["trials"]
        return {
            (t["mappo.actor_lr"], t["seed"], name): t[name] for t in trials for name in ("mean_service", "distance")
        }

    assert numbers(tmp_path) == pytest.approx(numbers(resumed_sweep.folder), rel=0, abs=0, nan_ok=True)


def test_a_trial_restored_after_its_final_report_reports_it_again_without_training(tmp_path, monkeypatch):
    from ray import tune

    _, plan = load_sweep(ROOT / "configs/sweep_smoke.yaml")
    (tmp_path / "metrics.json").write_text(json.dumps({"mean_service": 12.5}))
    reported = []
    monkeypatch.setattr(tune, "get_checkpoint", lambda: tune.Checkpoint.from_directory(tmp_path))
    monkeypatch.setattr(tune, "report", lambda metrics, **kwargs: reported.append((metrics, kwargs)))
    monkeypatch.setattr(sweep_run, "train_from_yaml", lambda *a, **k: pytest.fail("it trained again"))
    sweep_run.run_trial({"mappo.actor_lr": 1e-4, "seed": 0}, plan)
    assert reported == [({"mean_service": 12.5}, {})]
