"""The evaluator: common random numbers, reproducibility, the report's numbers, bad input."""

import json
import math

import pandas as pd
import pytest
import scipy.stats

from masp.cli import main
from masp.eval import Episode, episodes_from_seeds, evaluate, write_report
from masp.eval.paper import paper_validation_episodes
from masp.eval.runner import WALL_TIME_COLUMNS
from masp.eval.stats import compare, frame, paired_differences, summarize

METHODS = ["nearest", "dispatch", "guided", "exact_bound"]


@pytest.fixture(scope="module")
def rows():
    return evaluate(METHODS, {"preset": "paper"}, episodes_from_seeds(12, base_seed=100), progress=False)


def test_every_method_faces_the_same_demand(rows):
    df = pd.DataFrame(rows)
    per_episode = df.groupby("episode")["cumulative_trip_distance"].nunique()
    assert (per_episode == 1).all()  # everyone served everyone, on identical trips
    assert sorted(df["seed"].unique()) == list(range(100, 112))


def test_same_seeds_same_numbers_in_one_process_or_a_pool(rows):
    again = evaluate(
        METHODS, {"preset": "paper"}, episodes_from_seeds(12, base_seed=100), workers=2, chunk_size=5, progress=False
    )
    strip = lambda rs: [{k: v for k, v in r.items() if k not in WALL_TIME_COLUMNS} for r in rs]  # noqa: E731
    assert strip(rows) == strip(again)


def test_paired_differences_follow_the_papers_formula(rows):
    df = frame(rows)
    result = compare(df, "exact_bound")
    a = df[df.method == "nearest"].set_index("episode")["mean_wait"]
    b = df[df.method == "exact_bound"].set_index("episode")["mean_wait"]
    pct = (a - b) / b
    assert math.isclose(result["nearest"]["mean_wait"]["pct_diff"]["mean"], pct.mean())
    assert math.isclose(result["nearest"]["mean_wait"]["pct_diff"]["median"], pct.median())
    assert math.isclose(result["nearest"]["mean_wait"]["win_rate"], float((a < b).mean()))
    diff = a - b  # the absolute difference's 95% t-interval
    half = scipy.stats.t.ppf(0.975, len(diff) - 1) * diff.std(ddof=1) / math.sqrt(len(diff))
    low, high = result["nearest"]["mean_wait"]["diff_ci95"]
    assert math.isclose(low, diff.mean() - half) and math.isclose(high, diff.mean() + half)


def test_report_files_and_tables_agree_with_the_rows(rows, tmp_path):
    summary = write_report(rows, tmp_path, subject="guided", baseline="exact_bound")
    for name in (
        "episodes.csv",
        "summary.json",
        "results.md",
        "table2_episodes.csv",
        "table3_pct_difference.md",
        "table4_statistics.csv",
        "table5_pct_difference_statistics.csv",
        "boxplots.png",
        "figure3_mean_wait_vs_trip_distance.png",
        "figure5_end_time_vs_trip_distance.png",
    ):
        assert (tmp_path / name).exists(), name
    table4 = pd.read_csv(tmp_path / "table4_statistics.csv")
    guided_mean = table4[(table4.method == "guided") & (table4.statistic == "mean")]["W+IV"].item()
    assert math.isclose(guided_mean, summary["methods"]["guided"]["mean_service"]["mean"])
    table3 = pd.read_csv(tmp_path / "table3_pct_difference.csv")
    df = pd.DataFrame(rows)
    g = df[df.method == "guided"].set_index("episode")["end_time"]
    b = df[df.method == "exact_bound"].set_index("episode")["end_time"]
    assert table3["% diff end time"].tolist() == pytest.approx((100 * (g - b) / b).tolist())
    loaded = json.loads((tmp_path / "summary.json").read_text())
    assert loaded["baseline"] == "exact_bound" and 0 <= loaded["figures"]["figure3_mean_wait_r2"] <= 1


def test_unsolvable_episodes_are_reported_rows_not_numbers():
    rows = evaluate(["exact_bound"], {"preset": "paper", "max_wait": 1}, episodes_from_seeds(3), progress=False)
    assert all(r["status"].startswith("no solution") and math.isnan(r["mean_service"]) for r in rows)


def test_unknown_method_and_bad_env_fail_before_any_work():
    with pytest.raises(ValueError, match="unknown method 'magic'"):
        evaluate(["magic"], {}, episodes_from_seeds(1), progress=False)
    with pytest.raises(ValueError, match="capacity"):
        evaluate(["nearest"], {"capacity": 0}, episodes_from_seeds(1), progress=False)


def test_paper_validation_episodes_rebuild_the_logged_demand():
    episodes = paper_validation_episodes()
    assert [e.seed for e in episodes] == list(range(11, 21))
    assert all(len(e.scenario) == 6 for e in episodes)
    assert [r["request_time"] for r in episodes[0].scenario] == [0, 0, 0, 10, 20, 30]


def test_cli_reports_bad_input_without_a_traceback(capsys, tmp_path):
    assert main(["evaluate", "--methods", "nearest", "--env", "grid_size=1", "--out", str(tmp_path)]) == 2
    assert "grid_size" in capsys.readouterr().err


def test_ray_backend_gives_the_same_rows(rows):
    pytest.importorskip("ray")  # the optional `ray` extra
    on_ray = evaluate(
        METHODS,
        {"preset": "paper"},
        episodes_from_seeds(12, base_seed=100),
        backend="ray",
        chunk_size=4,
        progress=False,
    )
    strip = lambda rs: [{k: v for k, v in r.items() if k not in WALL_TIME_COLUMNS} for r in rs]  # noqa: E731
    assert strip(rows) == strip(on_ray)


PAPER_FAITHFUL = {"preset": "paper", "faithful": True}


def without_wall_time(csv_path) -> pd.DataFrame:
    df = pd.read_csv(csv_path)
    return df.drop(columns=[c for c in df.columns if c in WALL_TIME_COLUMNS])


def test_identical_runs_give_identical_episode_files_with_every_method(tmp_path):
    """Every method that needs no trained model, offline solvers included, on the faithful paper env:
    two runs and a run on two workers write the same episodes.csv apart from wall-time columns."""
    from masp.eval.methods import TAKES_PATH, available_methods

    methods = ",".join(m for m in available_methods() if m not in TAKES_PATH)
    files = []
    for name, workers in (("first", "1"), ("again", "1"), ("two_workers", "2")):
        out = tmp_path / name
        assert (
            main(
                [
                    "evaluate",
                    "--env",
                    "preset=paper",
                    "--env",
                    "faithful=true",
                    "--methods",
                    methods,
                    "--episodes",
                    "4",
                    "--seed",
                    "31",
                    "--workers",
                    workers,
                    "--quiet",
                    "--out",
                    str(out),
                ]
            )
            == 0
        )
        files.append(without_wall_time(out / "episodes.csv"))
    assert len(files[0]) == 4 * len(methods.split(","))
    pd.testing.assert_frame_equal(files[0], files[1])
    pd.testing.assert_frame_equal(files[0], files[2])


def test_early_ended_episodes_count_every_request_and_are_never_paired_with_other_passengers():
    # the faithful env ends once every request released so far is served: the dispatcher does that on a
    # few seeds (two among the first 400 from 1,000,000), before the last request appears
    scan = frame(evaluate(["dispatch"], PAPER_FAITHFUL, episodes_from_seeds(400, 1_000_000), progress=False))
    early_seeds = scan[scan["ended_early"]]["seed"].tolist()[:2]
    assert len(early_seeds) == 2
    episodes = [Episode(i, seed) for i, seed in enumerate([*early_seeds, 5, 6])]
    df = frame(evaluate(["dispatch", "exact_bound"], PAPER_FAITHFUL, episodes, progress=False))
    assert (df["requests"] == 6).all()  # every request the demand defines, released or not
    dispatch = df[df.method == "dispatch"].set_index("episode")
    early = dispatch["ended_early"]
    assert early.loc[[0, 1]].all() and not early.loc[[2, 3]].any()
    assert (dispatch.loc[early, "released"] < 6).all() and (dispatch.loc[early, "served"] < 6).all()
    summary = summarize(df)["dispatch"]
    assert summary["episodes_ended_early"] == 2 and summary["episodes_fully_served"] == 2
    assert summary["mean_service"]["n"] == 2  # the means are over the episodes that ran to their end
    assert summary["ended_early"]["mean_service"]["n"] == 2
    assert summary["served_rate"] == dispatch["served"].sum() / 24
    pairs = paired_differences(df, "dispatch", "exact_bound", "mean_service")
    assert sorted(pairs.index) == [2, 3]


def test_a_method_that_serves_nobody_is_reported_not_a_crash(tmp_path):
    rows = evaluate(["random", "nearest"], {"preset": "paper", "max_cycles": 6}, episodes_from_seeds(3), progress=False)
    assert all(r["served"] == 0 and r["ended_early"] for r in rows)  # cut off at t = 6, before t = 10's request
    summary = write_report(rows, tmp_path)
    random_play = summary["methods"]["random"]
    assert random_play["served_rate"] == 0 and random_play["episodes_ended_early"] == 3
    table4 = pd.read_csv(tmp_path / "table4_statistics.csv")
    assert table4["W+IV"].isna().all()


def test_a_learned_policy_gives_the_same_rows_on_two_workers(tmp_path):
    """The methods are built in this process before the workers start (torch's threads running): the
    workers must still run, and give the rows one process gives."""
    from stable_baselines3 import PPO

    from masp.envs import ShuttleGymEnv

    path = tmp_path / "untrained.zip"
    PPO("MlpPolicy", ShuttleGymEnv(preset="paper"), seed=0, device="cpu").save(path)
    runs = [
        evaluate(
            [f"policy:{path}", "nearest"],
            {"preset": "paper"},
            episodes_from_seeds(4),
            workers=workers,
            chunk_size=2,
            progress=False,
        )
        for workers in (1, 2)
    ]
    one, two = (pd.DataFrame(rows).drop(columns=list(WALL_TIME_COLUMNS)) for rows in runs)
    pd.testing.assert_frame_equal(one, two)
    assert len(one) == 8


def test_every_row_times_its_method_s_decisions():
    """Online methods: the mean and 99th percentile of each act() call's wall time; an offline method makes
    one decision, its schedule. Both are wall-time columns, the only ones a rerun may change."""
    rows = evaluate(["nearest", "rolling_exact", "exact_bound"], PAPER_FAITHFUL, episodes_from_seeds(2), progress=False)
    for row in rows:  # (a mean can exceed the 99th percentile: one slow first call in 500)
        assert 0 < row["decision_ms"] <= 1000 * row["seconds"], row["method"]
        assert 0 < row["decision_ms_p99"] <= 1000 * row["seconds"], row["method"]
    offline = [row for row in rows if row["method"] == "exact_bound"]
    assert all(row["decision_ms"] == row["decision_ms_p99"] for row in offline)
    assert set(WALL_TIME_COLUMNS) <= set(rows[0])


def test_the_paper_rows_show_the_passengers_each_method_served_beside_its_means(tmp_path):
    from masp.eval.paper import paper_side_by_side

    rows = evaluate(["nearest"], PAPER_FAITHFUL, paper_validation_episodes(), progress=False)
    paper_side_by_side(rows, tmp_path)
    table = pd.read_csv(tmp_path / "paper_rows_11_20.csv")
    assert table["nearest served"].tolist() == [row["served"] for row in rows]
    assert "nearest served" in (tmp_path / "paper_rows_11_20.md").read_text()
