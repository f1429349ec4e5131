"""Models that ship with masp load by name, through the safe loaders, and reproduce their README rows."""

import json

import pandas as pd
import pytest

from masp.data import PRETRAINED_MODELS, data_path
from masp.eval import episodes_from_seeds, evaluate
from masp.eval.runner import WALL_TIME_COLUMNS

MODELS = json.loads(PRETRAINED_MODELS.read_text())


def test_every_listed_model_ships():
    for name, model in MODELS.items():
        assert data_path(f"pretrained/{model['file']}").stat().st_size > 0, name


def test_a_pretrained_model_by_name_is_the_shipped_file():
    path = data_path("pretrained/paper_full.zip")
    env, episodes = {"preset": "paper", "faithful": True}, episodes_from_seeds(3, 1_000_000)
    by_name = evaluate(["policy:pretrained:paper_full"], env, episodes, progress=False)
    by_path = evaluate([f"policy:{path}"], env, episodes, progress=False)
    strip = lambda rows: [{k: v for k, v in r.items() if k not in WALL_TIME_COLUMNS} for r in rows]  # noqa: E731
    assert strip(by_name) == strip(by_path)


def test_an_unknown_pretrained_model_names_the_shipped_ones():
    with pytest.raises(ValueError, match=r"no pretrained policy model 'paper_fast'; shipped: policy:pretrained:"):
        evaluate(["policy:pretrained:paper_fast"], {"preset": "paper"}, episodes_from_seeds(1), progress=False)
    with pytest.raises(ValueError, match="no pretrained mappo model 'paper_full'"):
        evaluate(["mappo:pretrained:paper_full"], {"preset": "paper"}, episodes_from_seeds(1), progress=False)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(MODELS))
def test_a_pretrained_model_reproduces_its_readme_row(name):
    """The README's row, on the README's 1000 seeds (about a minute per model)."""
    model = MODELS[name]
    rows = evaluate(
        [f"{model['method']}:pretrained:{name}"],
        model["env"],
        episodes_from_seeds(1000, 1_000_000),
        workers=2,
        progress=False,
    )
    df = pd.DataFrame(rows)
    df = df[~df["ended_early"]]
    for metric, expected in model["expected"].items():
        assert round(float(df[metric].mean()), 2 if metric != "end_time" else 1) == expected, metric
