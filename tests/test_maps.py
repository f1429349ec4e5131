"""An episode on a road network's map (masp.eval.maps): the GIF's frames and the still's size, a vehicle inside an
edge drawn between its two nodes, frame counts refused before the episode, nothing left when writing fails;
the per-hour numbers of passenger records (masp.eval.hourly); ``masp render`` on a network task."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from masp.cli import main
from masp.envs import shuttle_v0
from masp.eval import maps
from masp.eval.hourly import hourly_plots, hourly_table
from masp.eval.maps import MapOptions, check_frames, clock, frame_count, point_along, record_map, write_map_episode
from masp.eval.methods import ONLINE
from masp.networks import RoadNetwork, random_network

pytest.importorskip("PIL")  # the render extra
Image = pytest.importorskip("PIL.Image")

NETWORK = random_network(30, seed=4)
STEPS = 40


def small_env(**options):
    return shuttle_v0.parallel_env(
        **{"task": "fleet_n4", "network": NETWORK, "max_cycles": STEPS, "poisson_horizon": 30, **options}
    )


def nearest():
    return ONLINE["nearest"][0]({})


class NeverActs:
    def reset(self, env, seed=None):
        pass

    def act(self, observations, infos):
        pytest.fail("the episode was played")


def test_a_gif_of_every_stride_th_step_and_a_still_of_the_size_asked(tmp_path):
    gif = tmp_path / "episode.gif"
    options = MapOptions(size=(320, 240), stride=3, step_seconds=10, start_hour=7, credit="© test credit")
    drawn = write_map_episode(small_env(), nearest(), gif, options, seed=1)
    steps = drawn.report["metrics"]["episode_length"]
    assert len(drawn.frames) == frame_count(steps, 3) == 1 + steps // 3 + (steps % 3 > 0)
    with Image.open(gif) as image:
        assert image.size == (320, 240) and image.n_frames == len(drawn.frames)  # the clock differs on each
    with Image.open(gif.with_suffix(".png")) as still:
        assert still.size == (320, 240) and still.format == "PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode.gif", "episode.png"]


def test_the_still_is_the_step_asked_for():
    drawn = record_map(small_env(), nearest(), MapOptions(size=(200, 200), stride=10, still_step=7), seed=2)
    assert drawn.still_step == 7 and drawn.still.shape == (200, 200, 3)
    assert len(drawn.frames) == frame_count(STEPS, 10)  # step 7 is off the stride: a still, not a frame


def test_a_vehicle_inside_an_edge_is_drawn_along_it_by_its_progress():
    network = RoadNetwork([(0.0, 0.0), (8.0, 4.0), (0.0, 4.0)], [0, 1, 2, 1], [1, 2, 0, 0], [4, 2, 1, 1])
    points = point_along(network, [0, 0, -1, 1], [1, 1, 1, 2], [3, 0, 3, 1])
    np.testing.assert_allclose(points[0], (2.0, 1.0))  # one step of four from node 0 towards node 1
    np.testing.assert_allclose(points[1:3], [(8.0, 4.0), (8.0, 4.0)])  # at the node; its source unknown
    np.testing.assert_allclose(points[3], (4.0, 4.0))  # half of the two steps from node 1 to node 2


def test_every_vehicle_of_an_episode_is_drawn_on_the_edge_it_drives():
    env = small_env()
    places = maps.VehiclePlaces(NETWORK, env.config.n_shuttles)
    inside = []

    def check(step=None):
        vehicles = env.world.shuttles
        places.update(vehicles)
        points, xy = places.points(vehicles), NETWORK.coordinates
        for vehicle, point, source in zip(vehicles, points, places.last):
            if vehicle.steps_left:
                tau = NETWORK.edge_time(int(source), vehicle.node)  # an edge: the vehicle came from its source
                start, end = xy[source], xy[vehicle.node]
                np.testing.assert_allclose(point, start + (tau - vehicle.steps_left) / tau * (end - start))
                inside.append(vehicle.index)
            else:
                np.testing.assert_allclose(point, xy[vehicle.node])

    from masp.core.episode import play_episode

    play_episode(env, nearest(), seed=3, on_reset=lambda *_: check(), on_step=check)
    assert inside  # some vehicle was drawn inside an edge


def test_the_clock_reads_hours_and_minutes_when_the_step_length_is_known():
    assert clock(0, 10, 6.0) == "06:00" and clock(359, 10, 6.0) == "06:59" and clock(360, 10, 6.0) == "07:00"
    assert clock(6, 600, 23.5) == "00:30" and clock(17, None) == "t=17"


def test_more_frames_than_the_limit_are_refused_in_one_line_before_the_episode():
    steps = maps.MAP_FRAMES.value
    with pytest.raises(ValueError, match=r"^stride=1: \d+ steps would draw \d+ map frames, more than") as caught:
        check_frames(steps, MapOptions(stride=1))
    assert "\n" not in str(caught.value)
    assert check_frames(steps - 1, MapOptions(size=(200, 200), stride=1)) == steps  # the reset and each step
    with pytest.raises(ValueError, match=r"^stride=1: "):
        record_map(small_env(max_cycles=steps), NeverActs(), MapOptions(stride=1), seed=0)
    with pytest.raises(ValueError, match="would take about"):  # within the frame count, past the memory limit
        check_frames(1000, MapOptions(size=(4096, 4096), stride=1))
    with pytest.raises(ValueError, match=r"^size width must be an integer >= 160, got 100"):
        MapOptions(size=(100, 200))


@pytest.mark.parametrize("failing", ["GIF", "PNG"])
def test_a_failed_write_leaves_nothing_behind(tmp_path, monkeypatch, failing):
    save = Image.Image.save

    def broken(self, fp, format=None, **kwargs):  # the GIF is written first, the still inside it
        if (format or "GIF") == failing:
            raise OSError("disk full")
        return save(self, fp, format=format, **kwargs)

    monkeypatch.setattr(Image.Image, "save", broken)
    with pytest.raises(OSError, match="disk full"):
        write_map_episode(small_env(max_cycles=6), nearest(), tmp_path / "e.gif", MapOptions(size=(200, 200)), 0)
    assert not list(tmp_path.iterdir())


def test_a_grid_env_is_refused_by_the_map():
    with pytest.raises(ValueError, match=r"^record_map draws an env on a road network"):
        record_map(shuttle_v0.parallel_env(task="fleet_n4"), NeverActs(), MapOptions())


# -- per hour -------------------------------------------------------------------------------------
def record(request, pickup=None, dropoff=None, status="served"):
    return {"request_time": request, "pickup_time": pickup, "dropoff_time": dropoff, "status": status}


ROWS = [
    {"method": "a", "episode": 0, "passengers": [record(359, 365, 401), record(360, status="abandoned")]},
    {"method": "a", "episode": 1, "passengers": [record(0, 12, 30), record(725, status="waiting")]},
    {"method": "b", "episode": 0, "passengers": [record(359, 371, 401), record(360, 366, 390)]},
]


def test_a_passenger_counts_in_the_hour_it_asked_for_a_ride():
    table = hourly_table(ROWS, step_seconds=10).set_index(["method", "hour"])
    assert list(table.loc["a"].index) == [0, 1, 2]  # steps 359 and 0, 360, 725 (every hour between kept)
    a0, a1, a2, b0, b1 = (table.loc[key] for key in [("a", 0), ("a", 1), ("a", 2), ("b", 0), ("b", 1)])
    assert (a0.requests, a0.served, a0.abandoned, a0.episodes) == (1.0, 1.0, 0.0, 2)  # per episode of 2
    assert (a1.requests, a1.served, a1.abandoned) == (0.5, 0.0, 0.5)
    assert (a2.requests, a2.served, a2.abandoned) == (0.5, 0.0, 0.0) and np.isnan(a2.mean_wait_min)  # waiting
    assert a0.mean_wait_min == pytest.approx((6 + 12) / 2 * 10 / 60)
    assert a0.mean_in_vehicle_min == pytest.approx((36 + 18) / 2 * 10 / 60)
    assert (b0.requests, b1.requests, b1.served) == (1.0, 1.0, 1.0) and b1.mean_wait_min == pytest.approx(1.0)


def test_the_hours_start_at_the_start_hour_and_are_written_as_csv_and_png(tmp_path):
    table = hourly_plots(ROWS, tmp_path, step_seconds=10, start_hour=23.5)
    b = table[table["method"] == "b"]
    assert list(b["clock"]) == ["23:00", "00:00", "01:00"] and list(b["hour"]) == [23, 24, 25]
    assert list(b["requests"]) == [0.0, 2.0, 0.0]  # 00:29:50 and 00:30:00; a's steps 0 and 725: 23:30 and 01:30
    one = hourly_table([{"method": "c", "passengers": [record(179), record(180)]}], 10, start_hour=23.5)
    assert list(one["clock"]) == ["23:00", "00:00"] and list(one["requests"]) == [1.0, 1.0]  # 23:59:50, 00:00
    read = pd.read_csv(tmp_path / "hourly.csv")
    assert list(read.columns) == list(table.columns) and len(read) == len(table)
    with Image.open(tmp_path / "hourly.png") as image:
        assert image.format == "PNG"


def test_periods_of_a_quarter_hour_start_on_the_quarter():
    """Steps of 10 s from 06:00: step 89 (06:14:50) in 06:00, step 90 (06:15) in 06:15, step 269 in 06:30."""
    rows = [{"method": "q", "passengers": [record(89), record(90), record(269, 270, 280)]}]
    table = hourly_table(rows, step_seconds=10, start_hour=6, minutes=15)
    assert list(table["clock"]) == ["06:00", "06:15", "06:30"] and list(table["hour"]) == [6, 6.25, 6.5]
    assert list(table["requests"]) == [1.0, 1.0, 1.0] and list(table["served"]) == [1.0, 1.0, 1.0]
    with pytest.raises(ValueError, match=r"^minutes must be"):
        hourly_table(rows, step_seconds=10, minutes=0)


def test_passenger_records_as_a_frame_and_rows_without_records():
    frame = pd.DataFrame([{**record(359, 360, 361), "method": "m"}, {**record(360), "method": "m"}])
    table = hourly_table(frame, step_seconds=10)
    assert list(table["requests"]) == [1.0, 1.0] and list(table["episodes"]) == [1, 1]
    with pytest.raises(ValueError, match=r"^rows\[0\] holds no 'method' and 'passengers' records"):
        hourly_table([{"method": "m", "served": 3}], step_seconds=10)
    with pytest.raises(ValueError, match=r"^step_seconds must be"):
        hourly_table(ROWS, step_seconds=0)


# -- masp render ----------------------------------------------------------------------------------
def test_render_draws_the_map_of_a_network_task(tmp_path, capsys):
    gif = tmp_path / "city.gif"
    argv = ["render", "--task", "network_n8", "--env", "max_cycles=20", "--method", "nearest", "--stride", "5"]
    assert main([*argv, "--out", str(gif)]) == 0
    assert capsys.readouterr().out.rstrip().endswith(f"wrote {gif} and {gif.with_suffix('.png')}")
    with Image.open(gif) as image:
        assert image.n_frames == frame_count(20, 5) and image.size == MapOptions().size
