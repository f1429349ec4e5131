"""Models that ship with masp load by name, through the safe loaders, and reproduce their README rows."""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from masp.cli import main
from masp.data import PRETRAINED_MODELS, data_path
from masp.envs.shuttle.tasks import TASKS
from masp.eval import episodes_from_seeds, evaluate
from masp.eval.runner import WALL_TIME_COLUMNS

MODELS = json.loads(PRETRAINED_MODELS.read_text())
README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_every_listed_model_ships_for_a_task_and_the_readme_shows_its_row():
    for name, model in MODELS.items():
        assert data_path(f"pretrained/{model['file']}").stat().st_size > 0, name
        assert model["task"] in TASKS, name
        # by the name it is called by (its entry's "name": two methods' models of one task share it), else its key
        called = model.get("name", name)
        row = next(line for line in README.splitlines() if f"`{model['method']}:pretrained:{called}`" in line)
        assert f"{model['expected']['mean_service']:.2f}" in row, f"{name}: the README row shows another W+IV"


def test_a_pretrained_model_by_name_is_the_shipped_file():
    path = data_path("pretrained/paper_full.zip")
    env, episodes = {"task": "paper"}, episodes_from_seeds(3, 1_000_000)
    by_name = evaluate(["policy:pretrained:paper_full"], env, episodes, progress=False)
    by_path = evaluate([f"policy:{path}"], env, episodes, progress=False)
    strip = lambda rows: [{k: v for k, v in r.items() if k not in WALL_TIME_COLUMNS} for r in rows]  # noqa: E731
    assert strip(by_name) == strip(by_path)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_each_pretrained_model_plays_its_task(name):
    model = MODELS[name]
    task = TASKS[model["task"]]
    (row,) = evaluate(
        [f"{model['method']}:pretrained:{name}"],
        {"task": model["task"]},
        episodes_from_seeds(1, task.seed),
        progress=False,
    )
    assert row["served"] == row["requests"]


def test_a_model_that_names_its_env_options_drives_in_them_beside_planners():
    # corrected_stop acts with stop actions; the corrected task steers by turns. The evaluator drives the
    # model in its own options, as it drives planners in theirs, on the same seeded demand.
    assert MODELS["corrected_stop"]["env"] == {"action_mode": "stop", "action_masks": True}
    episodes = episodes_from_seeds(2, 1_000_000)
    rows = evaluate(
        ["mappo:pretrained:corrected_stop", "rolling_exact"], {"task": "corrected"}, episodes, progress=False
    )
    model, planner = rows[0::2], rows[1::2]
    assert [r["served"] for r in model] == [r["requests"] for r in model] == [r["requests"] for r in planner]
    with pytest.raises(
        ValueError,
        match="16 actions with action masks, but this env has 1 agent, observations of size 80, 4 actions without",
    ):
        evaluate(["mappo:pretrained:corrected_stop"], {"task": "corrected"}, episodes, same_env=True, progress=False)


def test_an_unknown_pretrained_model_names_the_shipped_ones():
    with pytest.raises(ValueError, match=r"no pretrained policy model 'paper_fast'; shipped: policy:pretrained:"):
        evaluate(["policy:pretrained:paper_fast"], {"preset": "paper"}, episodes_from_seeds(1), progress=False)
    with pytest.raises(ValueError, match="no pretrained mappo model 'paper_full'"):
        evaluate(["mappo:pretrained:paper_full"], {"preset": "paper"}, episodes_from_seeds(1), progress=False)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(MODELS))
def test_a_pretrained_model_reproduces_its_readme_row(name):
    """The README's row, on its task's seeds (a minute or two per model on 2 cores)."""
    model = MODELS[name]
    task = TASKS[model["task"]]
    rows = evaluate(
        [f"{model['method']}:pretrained:{name}"],
        {"task": model["task"]},
        episodes_from_seeds(task.episodes, task.seed),
        workers=2,
        progress=False,
    )
    df = pd.DataFrame(rows)
    df = df[~df["ended_early"]]
    for metric, expected in model["expected"].items():
        assert round(float(df[metric].mean()), 2 if metric != "end_time" else 1) == expected, metric


def test_render_drives_a_shipped_model_in_the_env_evaluate_does(tmp_path, capsys):
    gif = tmp_path / "episode.gif"
    argv = ["render", "--task", "corrected", "--method", "mappo:pretrained:corrected_stop", "--out", str(gif)]
    assert main(argv) == 0  # in its stop actions with masks, as evaluate drives it
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    capsys.readouterr()
    assert main([*argv, "--same-env"]) == 2  # exactly the task's env: turn actions, which the model does not know
    err = capsys.readouterr().err.strip()
    assert err.startswith("masp render: error:") and "16 actions with action masks, but this env has" in err, err


# What each refusal below may have imported: none of the heavy modules (seconds to import on a busy machine).
REFUSAL_PROBE = """
import sys
from masp.cli import main
code = main(sys.argv[1:])
print(code, *sorted(m for m in ("pandas", "scipy", "matplotlib", "torch", "ortools") if m in sys.modules))
"""


@pytest.mark.parametrize(
    "task, methods, message",
    [
        ("fleet_n4", "nearest,nearst", "unknown method 'nearst' in 'nearst'; did you mean 'nearest'?"),
        (
            "corrected",
            "a=mappo:pretrained:corrected_stop,b=mappo:pretrained:corected_stop",
            "no pretrained mappo model 'corected_stop'",
        ),
    ],
)
def test_a_misspelt_method_is_refused_before_anything_heavy_is_imported(task, methods, message, tmp_path):
    argv = ["evaluate", "--task", task, "--methods", methods, "--out", str(tmp_path / "out")]
    done = subprocess.run([sys.executable, "-c", REFUSAL_PROBE, *argv], capture_output=True, text=True, timeout=120)
    assert done.stdout.split() == ["2"], done.stdout  # refused, and none of the heavy modules imported
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
