"""Episodes without requests are valid everywhere, the JSON masp writes is strict, and every table shows the
passengers served and unserved beside W+IV (a mean over served passengers only)."""

import json
import math

import numpy as np
import pandas as pd
import pytest
from rich.console import Console

from masp.cli import main
from masp.core.strict_json import dumps, finite_or_none
from masp.data import data_path
from masp.eval import episodes_from_scenarios, evaluate, write_report
from masp.eval.methods import TAKES_PATH, available_methods
from masp.eval.report import print_results
from masp.eval.stats import compare, frame, summarize

PAPER = {"preset": "paper"}
# A fleet task at a Poisson rate near 0 and no request at t = 0: its seeded episodes have no requests.
QUIET_FLEET = {"task": "fleet_n4", "initial_requests": 0, "poisson_rate": 1e-9}
SIX = [
    {"origin": [1, 1], "destination": [8, 8], "request_time": 0},
    {"origin": [2, 7], "destination": [6, 3], "request_time": 0},
    {"origin": [9, 0], "destination": [0, 9], "request_time": 0},
    {"origin": [4, 4], "destination": [5, 9], "request_time": 10},
    {"origin": [7, 2], "destination": [3, 6], "request_time": 20},
    {"origin": [0, 5], "destination": [9, 5], "request_time": 30},
]


def strict_loads(text: str):
    """json.loads that refuses NaN and Infinity, as every strict JSON parser does."""

    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def rllib_policy_file(folder, env_options: dict) -> str:
    """An RLlib run's exported policy file with untrained weights (what ``rllib:PATH`` plays)."""
    from masp.algos.rllib.policy import mlp, write_policy
    from masp.envs.shuttle.env import ShuttleParallelEnv

    env = ShuttleParallelEnv(**env_options)
    agent = env.possible_agents[0]
    obs_dim = env.observation_space(agent)["observation"].shape[0]
    n_actions = int(env.action_space(agent).n)
    header = {"obs_dim": obs_dim, "n_actions": n_actions, "hidden_sizes": [16], "activation": "tanh"}
    return str(write_policy(folder, mlp(obs_dim, n_actions, (16,), "tanh").state_dict(), header))


@pytest.fixture(scope="module")
def empty_rows(tmp_path_factory):
    """Every method of ``available_methods()`` on episodes without requests, beside episodes with some."""
    folder = tmp_path_factory.mktemp("models")
    sb3 = data_path("pretrained/paper_full.zip")  # the shipped paper model, also played as a shared (IPPO) policy
    fleet_methods = [
        "mappo:pretrained:fleet_n4",
        "adp:pretrained:fleet_n4",
        f"rllib:{rllib_policy_file(folder, QUIET_FLEET)}",
    ]
    fleet_methods += ["nearest", "reinsert_6", "rolling_ortools", "offline_darp", "offline_service"]  # 4 vehicles
    single = [m for m in available_methods() if m not in TAKES_PATH] + [f"policy:{sb3}", f"ippo:{sb3}"]
    paper = evaluate(single, PAPER, episodes_from_scenarios([[], SIX, []]), progress=False)
    fleet = evaluate(fleet_methods, QUIET_FLEET, episodes_from_scenarios([[]]), progress=False)
    return paper, fleet


def test_every_method_plays_an_episode_without_requests(empty_rows):
    paper, fleet = empty_rows
    played = {row["method"] for row in paper + fleet}
    assert played == set(available_methods())  # offline_darp and exact_bound crashed here (max(), 1 / 0)
    with_requests = [row for row in paper if row["episode"] == 1]
    assert all(row["requests"] == row["served"] + row["unserved"] == 6 for row in with_requests)
    for row in [row for row in paper if row["episode"] != 1] + fleet:
        assert (row["requests"], row["served"], row["unserved"], row["ended_early"]) == (0, 0, 0, False)
        assert math.isnan(row["mean_service"]) and row["status"] == "ok", row["method"]


def test_episodes_without_requests_are_counted_apart_and_left_out_of_the_means(empty_rows, tmp_path):
    paper, _ = empty_rows
    summary = write_report(paper, tmp_path, subject="nearest", baseline="exact_bound")
    for method, entry in summary["methods"].items():
        assert entry["episodes"] == 3 and entry["episodes_without_requests"] == 2, method
        assert entry["mean_service"]["n"] == 1 and not math.isnan(entry["mean_service"]["mean"]), method
        assert entry["distance"]["n"] == 1, method  # the empty episodes' distance is not averaged in either
        assert (entry["requests"], entry["served"], entry["unserved"], entry["served_rate"]) == (6, 6, 0, 1.0)
        assert entry["episodes_fully_served"] == 1 and entry["episodes_ended_early"] == 0
    paired = summary["paired"]["nearest"]["mean_service"]
    assert paired["episodes"] == 1 and (paired["served"], paired["baseline_served"]) == (6, 6)
    assert not paired["serves_fewer"] and paired["episodes_serving_fewer"] == 0
    results = pd.read_csv(tmp_path / "results.csv")
    assert results["no requests"].tolist() == [2] * len(results)


def test_an_evaluation_of_only_empty_episodes_writes_strict_json(empty_rows, tmp_path):
    _, fleet = empty_rows
    summary = write_report(fleet, tmp_path)
    loaded = strict_loads((tmp_path / "summary.json").read_text())  # NaN here before: not JSON
    nearest = loaded["methods"]["nearest"]
    assert nearest["mean_service"]["mean"] is None and nearest["mean_service"]["ci95"] == [None, None]
    assert nearest["served_rate"] is None and nearest["episodes_without_requests"] == 1
    assert loaded["paired"]["nearest"]["mean_service"]["episodes"] == 0
    assert math.isnan(summary["methods"]["nearest"]["mean_service"]["mean"])  # in memory, still a float


def test_strict_json_writes_null_for_every_non_finite_number():
    value = {"a": math.nan, "b": [math.inf, -math.inf, 1.5], "c": (np.float32("nan"), np.int64(3)), "d": "NaN"}
    value["e"] = np.array([[1.0, np.nan]])
    expected = {"a": None, "b": [None, None, 1.5], "c": [None, 3], "d": "NaN", "e": [[1.0, None]]}
    assert strict_loads(dumps(value)) == expected
    assert finite_or_none(np.float64(2.0)) == 2.0
    with pytest.raises(ValueError, match="not JSON compliant"):
        dumps({"x": object()}, default=lambda _: math.nan)  # a number it cannot see is refused, never written


def stranding(rows: list[dict], method: str) -> list[dict]:
    """``method``'s rows as if it had left the slowest passenger of its first episode behind: one fewer
    served, and a better mean over the rest (what a policy that strands a passenger scores)."""
    out = [dict(row) for row in rows]
    first = next(row for row in out if row["method"] == method)
    first["served"] -= 1
    first["unserved"] += 1
    first["mean_service"] -= 5.0
    return out


def test_a_method_that_strands_a_passenger_is_flagged_beside_its_better_w_iv(tmp_path):
    rows = evaluate(["nearest", "exact_bound"], PAPER, episodes_from_scenarios([SIX, SIX[:4]]), progress=False)
    rows = stranding(rows, "nearest")
    paired = compare(frame(rows), "exact_bound")["nearest"]["mean_service"]
    counts = [paired[key] for key in ("served", "unserved", "baseline_served", "baseline_unserved")]
    assert counts == [9, 1, 10, 0]
    assert paired["serves_fewer"] and paired["episodes_serving_fewer"] == 1
    summary = write_report(rows, tmp_path, subject="nearest", baseline="exact_bound")
    assert summary["methods"]["nearest"]["unserved"] == 1
    results = pd.read_csv(tmp_path / "results.csv", keep_default_na=False).set_index("method")
    assert (results.loc["nearest", "served"], results.loc["nearest", "unserved"]) == (9, 1)
    assert results.loc["nearest", "note"] == "served 1 fewer than exact_bound"
    assert results.loc["exact_bound", "note"] == ""
    table2 = pd.read_csv(tmp_path / "table2_episodes.csv", keep_default_na=False)
    assert table2["note"].tolist() == ["served 1 fewer than exact_bound", ""]
    assert table2["nearest unserved"].tolist() == [1, 0] and table2["exact_bound served"].tolist() == [6, 4]
    table3 = pd.read_csv(tmp_path / "table3_pct_difference.csv", keep_default_na=False)
    assert table3["served - baseline"].tolist() == [-1, 0] and table3["note"].iloc[0] != ""
    table4 = pd.read_csv(tmp_path / "table4_statistics.csv").set_index(["method", "statistic"])
    assert table4.loc[("nearest", "mean"), "unserved"] == 0.5
    table5 = pd.read_csv(tmp_path / "table5_pct_difference_statistics.csv").set_index("statistic")
    assert table5.loc["min", "served - baseline"] == -1
    console = Console(width=80, record=True)
    print_results(summary, console)
    text = console.export_text()
    nearest_line = next(line for line in text.splitlines() if line.strip().startswith("nearest"))
    assert nearest_line.split()[4:6] == ["9", "1"]  # served, unserved
    assert " !" in nearest_line and "! served fewer passengers than exact_bound" in text


def test_summarize_counts_every_request_served_or_not():
    rows = evaluate(["random"], {**PAPER, "max_cycles": 12}, episodes_from_scenarios([SIX[:3], []]), progress=False)
    entry = summarize(frame(rows))["random"]
    assert entry["requests"] == 3 and entry["served"] + entry["unserved"] == 3
    assert entry["episodes_without_requests"] == 1


def test_the_printed_summary_fits_an_80_column_terminal(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    methods = "lookahead_insert,offline_service,nearest,exact_bound"
    out = tmp_path / "a_results_folder_with_a_rather_long_name_that_a_user_might_choose" / "evaluate"
    argv = ["evaluate", "--env", "preset=paper", "--methods", methods, "--episodes", "2", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "lookahead_insert" in printed and "served" in printed and "served fewer" not in printed  # all 12 served
    assert max(len(line) for line in printed.splitlines()) <= 80, printed
    assert "| method |" in (out / "results.md").read_text()  # the full markdown stays in the file


def test_the_metrics_masp_render_prints_for_an_episode_without_requests_are_strict_json(tmp_path, capsys):
    pytest.importorskip("PIL")  # the render extra
    env = ["--env", "demand=poisson", "--env", "poisson_rate=0", "--env", "initial_requests=0", "--env", "max_cycles=3"]
    assert main(["render", *env, "--method", "nearest", "--out", str(tmp_path / "empty.gif")]) == 0
    printed = capsys.readouterr().out
    metrics = strict_loads(printed[: printed.rindex("}") + 1])  # NaN before
    assert (metrics["requests"], metrics["mean_service"], metrics["end_time"]) == (0, None, None)
