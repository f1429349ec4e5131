"""The evaluator on a fleet whose steps have a length: passengers kept per row, numbers per quarter hour, the
transport table and the paired unserved share (issue #27)."""

import numpy as np
import pandas as pd
import pytest

from masp.demand import NodeDemand
from masp.eval import episodes_from_seeds, evaluate, write_report
from masp.eval.maps import episode_clock
from masp.eval.stats import compare, frame
from masp.networks import random_network

NETWORK = random_network(30, seed=1)
DEMAND = NodeDemand(np.ones(30), rate=0.6, step_seconds=60, start_hour=7)  # a minute a step from 07:00
ENV = {
    "network": NETWORK,
    "node_demand": DEMAND,
    "n_shuttles": 2,
    "capacity": 2,
    "poisson_horizon": 30,
    "max_cycles": 40,
    "max_wait": 6,
    "observation": "full",
    "action_mode": "stop",
    "action_masks": True,
    "stay_action": True,
    "guidance": "off",
    "reward": "service",
}


@pytest.fixture(scope="module")
def rows():
    return evaluate(["nearest", "random"], ENV, episodes_from_seeds(3, 5), progress=False, keep_passengers=True)


def test_rows_keep_every_passengers_times_and_status_when_asked(rows):
    for row in rows:
        assert len(row["passengers"]) == row["released"]  # the report's passengers: the released requests
        assert set(row["passengers"][0]) == {"request_time", "pickup_time", "dropoff_time", "status"}
        statuses = pd.Series([p["status"] for p in row["passengers"]]).value_counts()
        assert statuses.get("served", 0) == row["served"] and statuses.get("abandoned", 0) == row["abandoned"]
    assert sum(row["abandoned"] for row in rows) > 0  # the windows bind: some requests leave
    plain = evaluate(["nearest"], ENV, episodes_from_seeds(1, 5), progress=False)
    assert "passengers" not in plain[0]


def test_the_report_writes_quarter_hours_and_the_transport_table(rows, tmp_path):
    clock = episode_clock(ENV)
    assert clock == (60, 7)
    summary = write_report(rows, tmp_path, clock=clock)
    hourly = pd.read_csv(tmp_path / "hourly.csv")
    times = {p["request_time"] for row in rows for p in row["passengers"]}  # from step 1 to 30: 07:01 .. 07:30
    quarters = range((7 * 60 + min(times)) // 15, (7 * 60 + max(times)) // 15 + 1)
    assert list(hourly["clock"].unique()) == [f"{q * 15 // 60:02d}:{q * 15 % 60:02d}" for q in quarters]
    assert list(hourly["clock"].unique())[:2] == ["07:00", "07:15"]
    for method, group in hourly.groupby("method"):
        mine = [row for row in rows if row["method"] == method]
        assert group["requests"].sum() == pytest.approx(np.mean([row["released"] for row in mine]))
        assert group["abandoned"].sum() == pytest.approx(np.mean([row["abandoned"] for row in mine]))
    assert "passengers" not in pd.read_csv(tmp_path / "episodes.csv").columns
    transport = pd.read_csv(tmp_path / "transport.csv").set_index("method")
    nearest = summary["methods"]["nearest"]
    assert transport.loc["nearest", "served %"] == pytest.approx(100 * nearest["served_rate"])
    assert transport.loc["nearest", "rejected / episode"] == pytest.approx(nearest["abandoned"]["mean"])
    assert 1 <= transport.loc["nearest", "detour"] and 0 < transport.loc["nearest", "empty driving %"] < 100
    assert str(transport.loc["random", "unserved % - baseline, paired (95% CI)"]) == "nan"  # the baseline
    assert transport.loc["nearest", "unserved % - baseline, paired (95% CI)"].startswith(("+", "-"))


def test_the_unserved_share_is_compared_per_episode_over_every_request():
    row = {"mean_wait": 1.0, "mean_in_vehicle": 2.0, "mean_service": 3.0, "end_time": 9, "status": "ok"}
    df = frame(
        [
            {**row, "method": "a", "episode": 0, "requests": 10, "served": 9},  # 10% unserved
            {**row, "method": "a", "episode": 1, "requests": 4, "served": 4},
            {**row, "method": "b", "episode": 0, "requests": 10, "served": 6},  # 40%
            {**row, "method": "b", "episode": 1, "requests": 4, "served": 3},  # 25%
        ]
    )
    paired = compare(df, "b")["a"]["unserved_rate"]
    assert paired["mean_diff"] == pytest.approx(((0.1 - 0.4) + (0.0 - 0.25)) / 2)
    assert paired["episodes"] == 2 and paired["win_rate"] == 1.0


def test_masp_evaluate_on_a_city_task_writes_its_tables_and_pictures(tmp_path):
    """Five minutes of helsinki_50 from the shipped extract, offline: the tables, the quarter hours and the
    subject's episode on the map."""
    from PIL import Image

    from masp.cli import main

    out = tmp_path / "city"
    argv = ["evaluate", "--task", "helsinki_50", "--methods", "nearest", "--episodes", "1", "--env", "max_cycles=30"]
    assert main([*argv, "--out", str(out), "--quiet"]) == 0
    for name in ("results.md", "transport.md", "hourly.csv", "hourly.png", "map.png"):
        assert (out / name).stat().st_size > 0, name
    with Image.open(out / "map.gif") as gif:
        assert gif.n_frames == 30 // 6 + 1  # a frame a minute of 10 s steps, and the first
    assert list(pd.read_csv(out / "hourly.csv")["clock"]) == ["06:00"]
