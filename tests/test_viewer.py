"""The shuttle env's renderer: RGB frames with their legend and caption, the text grid, the headless window,
GIF recording, and the error that names the extra to install when pillow or matplotlib is missing."""

import sys
import types

import matplotlib
import numpy as np
import pytest
from PIL import Image

from masp.envs import shuttle_v0
from masp.envs.shuttle import ShuttleConfig, viewer
from masp.envs.shuttle.viewer import Viewer, record_episode, save_gif

matplotlib.use("Agg")


def reset_env(**kwargs):
    env = shuttle_v0.parallel_env(**kwargs)
    env.reset(seed=0)
    return env


def cell_pixels(env, frame, cell):
    """The interior pixels of ``cell`` in ``frame`` (the grid starts below the header strip)."""
    viewer = env._viewer
    row, col = viewer._cell_origin(*cell)
    row += frame.shape[0] - viewer.height * viewer.cell - 1
    return frame[row : row + viewer.cell - 1, col : col + viewer.cell - 1]


def test_rgb_array_is_a_uint8_image_of_a_sensible_size():
    env = reset_env(render_mode="rgb_array")
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert 400 <= frame.shape[0] <= 800 and 400 <= frame.shape[1] <= 800


def test_the_shuttle_cell_differs_from_an_empty_cell_and_the_frame_follows_a_move():
    env = reset_env(render_mode="rgb_array")
    world = env.world
    world.waiting = []  # nothing but the shuttle on the grid, so (0, 0) is empty
    for shuttle in world.shuttles:
        shuttle.guidance.rects = ()
    before = env.render()
    assert (world.shuttles[0].x, world.shuttles[0].y) == (5, 5)
    assert not np.array_equal(cell_pixels(env, before, (5, 5)), cell_pixels(env, before, (0, 0)))
    world.shuttles[0].y = 6
    after = env.render()
    assert not np.array_equal(before, after)
    np.testing.assert_array_equal(cell_pixels(env, after, (5, 5)), cell_pixels(env, after, (0, 0)))


def test_heading_is_visible():
    env = reset_env(render_mode="rgb_array")
    shuttle = env.world.shuttles[0]
    cells = []
    for heading in range(4):
        shuttle.heading = heading
        cells.append(cell_pixels(env, env.render(), shuttle.cell))
    for i in range(4):
        for j in range(i):
            assert not np.array_equal(cells[i], cells[j]), (i, j)


def test_load_and_destinations_are_drawn():
    env = reset_env(render_mode="rgb_array")
    shuttle, passenger = env.world.shuttles[0], env.world.waiting[0]
    empty = env.render()
    env.world.waiting.remove(passenger)
    passenger.status, passenger.pickup_time, passenger.shuttle = "onboard", 0, 0
    shuttle.onboard.append(passenger)
    loaded = env.render()
    assert not np.array_equal(cell_pixels(env, empty, shuttle.cell), cell_pixels(env, loaded, shuttle.cell))
    destination = cell_pixels(env, loaded, passenger.destination)
    assert (destination == env._viewer.colours[0]).all(axis=-1).any()


def test_ansi_grid_shows_the_shuttle_and_the_requests():
    env = reset_env(render_mode="ansi")
    text = env.render()
    lines = text.splitlines()
    width, height = env.config.grid_size
    grid, status = lines[:height], lines[height:]
    assert all(len(line) == width for line in grid)
    assert grid[height - 1 - 5][5] == "^"  # row of y = 5, counted from the top row y = h-1
    for p in env.world.waiting:
        if p.origin != (5, 5):
            assert grid[height - 1 - p.origin[1]][p.origin[0]] == "o"
    assert status == [f"t=0  waiting={len(env.world.waiting)}  onboard=0  served=0"]
    env.world.shuttles[0].heading = 1
    assert env.render().splitlines()[height - 1 - 5][5] == ">"


def test_human_mode_under_agg_returns_none_and_reuses_its_figure():
    import matplotlib.pyplot as plt

    env = reset_env(render_mode="human")
    assert env.render() is None
    figure = env._viewer._figure
    env.step({agent: 0 for agent in env.agents})  # human mode renders on every step
    assert env._viewer._figure is figure
    env.close()
    assert not plt.fignum_exists(figure.number)


def test_fleet_on_a_big_grid_renders():
    env = reset_env(n_shuttles=4, grid_size=20, demand="poisson", render_mode="rgb_array")
    rng = np.random.default_rng(0)
    for _ in range(10):
        env.step({agent: int(rng.integers(3)) for agent in env.agents})
    frame = env.render()
    assert frame.dtype == np.uint8 and max(frame.shape[:2]) <= 900
    # Four shuttles stacked on the centre cell at reset still each show their own colour.
    stacked = reset_env(n_shuttles=4, grid_size=20, render_mode="rgb_array")
    centre = cell_pixels(stacked, stacked.render(), (10, 10))
    for colour in stacked._viewer.colours:
        assert (centre == colour).all(axis=-1).any()


def test_64_shuttles_on_a_60_grid_stay_bounded():
    env = reset_env(n_shuttles=64, grid_size=60, demand="poisson", render_mode="rgb_array")
    assert max(env.render().shape[:2]) <= 900


def test_unknown_mode_is_refused():
    env = reset_env(render_mode="rgb_array")
    with pytest.raises(ValueError, match="render mode"):
        Viewer(env.config).render(env.world, "svg")


def test_gif_round_trip(tmp_path):
    frames = [np.full((30, 40, 3), value, np.uint8) for value in (0, 80, 160, 240)]
    path = save_gif(frames, tmp_path / "grey.gif", fps=5)
    with Image.open(path) as gif:
        assert gif.n_frames == 4 and gif.size == (40, 30)
        assert gif.info["duration"] == 200


@pytest.mark.parametrize(
    "frames, message",
    [
        ([], "at least one frame"),
        ([np.zeros((4, 4, 3), np.uint8), np.zeros((4, 5, 3), np.uint8)], "frame 1 has shape"),
        ([np.zeros((4, 4), np.uint8)], "H x W x 3"),
        ([np.zeros((4, 4, 3), np.float32)], "uint8"),
    ],
)
def test_save_gif_refuses_bad_frames(tmp_path, frames, message):
    with pytest.raises(ValueError, match=message):
        save_gif(frames, tmp_path / "bad.gif")


def test_record_episode_with_random_actions(tmp_path):
    env = shuttle_v0.parallel_env(render_mode="rgb_array", max_cycles=30)
    info = record_episode(env, None, tmp_path / "random.gif", seed=1)
    assert info is not None and info["metrics"]["episode_length"] == 30
    with Image.open(tmp_path / "random.gif") as gif:
        assert gif.n_frames == 31  # the reset frame and one per step; the clock makes them differ


def test_record_episode_cut_by_max_steps_returns_none(tmp_path):
    env = shuttle_v0.parallel_env(render_mode="rgb_array")

    class Forward:
        def reset(self, env, seed=None):
            self.env, self.calls = env, 0

        def act(self, observations, infos):
            self.calls += 1
            return {agent: 0 for agent in self.env.agents}

    forward = Forward()
    assert record_episode(env, forward, tmp_path / "cut.gif", seed=0, max_steps=3) is None
    assert forward.calls == 3
    with Image.open(tmp_path / "cut.gif") as gif:
        assert gif.n_frames == 4


def test_record_episode_is_reproducible_from_its_seed(tmp_path):
    env = shuttle_v0.parallel_env(render_mode="rgb_array", max_cycles=20)
    first = record_episode(env, None, tmp_path / "a.gif", seed=7)
    second = record_episode(env, None, tmp_path / "b.gif", seed=7)
    assert first["passengers"] == second["passengers"]
    assert (tmp_path / "a.gif").read_bytes() == (tmp_path / "b.gif").read_bytes()


def recorded_frames(monkeypatch, env, policy=None, **kwargs) -> list[np.ndarray]:
    """The frames record_episode hands to save_gif (before the GIF's palette changes their colours)."""
    frames = []
    monkeypatch.setattr(viewer, "save_gif", lambda recorded, path, fps: frames.extend(recorded))
    record_episode(env, policy, "unused.gif", **kwargs)
    return frames


@pytest.mark.parametrize("render_mode", ["ansi", None])
def test_record_episode_draws_a_shuttle_env_of_any_render_mode(monkeypatch, render_mode):
    rgb = recorded_frames(monkeypatch, shuttle_v0.parallel_env(render_mode="rgb_array", max_cycles=5), seed=2)
    other = recorded_frames(monkeypatch, shuttle_v0.parallel_env(render_mode=render_mode, max_cycles=5), seed=2)
    assert len(rgb) == 6 and all(np.array_equal(a, b) for a, b in zip(rgb, other, strict=True))


def test_record_episode_refuses_an_env_that_is_not_a_shuttle_env(tmp_path):
    other = types.SimpleNamespace(render_mode="rgb_array", possible_agents=["a"], agents=[])
    with pytest.raises(ValueError, match=r"record_episode draws a shuttle env.*got SimpleNamespace"):
        record_episode(other, None, tmp_path / "x.gif")


def grid_top(env, frame) -> int:
    return frame.shape[0] - env.config.grid_size[1] * viewer.cell_size(env.config.grid_size) - 1


def holds(pixels, colour) -> bool:
    return bool((pixels == np.asarray(colour).round()).all(axis=-1).any())


@pytest.mark.parametrize("grid_size", [10, 3])
def test_every_frame_shows_a_legend_of_its_symbols_above_the_grid(grid_size):
    env = reset_env(render_mode="rgb_array", grid_size=grid_size)
    env.world.waiting = []  # nothing on the grid, so each symbol's colour above it comes from the legend
    frame = env.render()
    above = frame[: grid_top(env, frame)]
    symbols = [env._viewer.colours[0], viewer.FRESH_REQUEST, viewer.LONG_WAIT, viewer.LOAD_FULL, viewer.OUTLINE]
    for colour in symbols:
        assert holds(above, colour), colour
    legend = above[viewer.TEXT_LINE :]
    assert (legend != viewer.LEGEND_BACKGROUND).any(axis=-1).mean() > 0.05  # symbols and their labels
    np.testing.assert_array_equal(legend, env._viewer._legend)


def test_a_caption_heads_the_frame_and_leaves_the_rest_alone():
    env = reset_env(render_mode="rgb_array")
    plain = Viewer(env.config).rgb_array(env.world)
    first = Viewer(env.config, caption=viewer.episode_caption("rolling_exact", 7)).rgb_array(env.world)
    second = Viewer(env.config, caption=viewer.episode_caption("nearest", 8)).rgb_array(env.world)
    assert first.shape[0] == plain.shape[0] + viewer.TEXT_LINE  # the caption takes a line of its own
    np.testing.assert_array_equal(first[viewer.TEXT_LINE :], plain)  # status line, legend and grid as before
    assert not np.array_equal(first[: viewer.TEXT_LINE], second[: viewer.TEXT_LINE])
    assert holds(first[: viewer.TEXT_LINE], viewer.HEADER_TEXT)


def test_episode_caption_names_the_method_and_the_seed():
    assert viewer.episode_caption("rolling_exact", 7) == "rolling_exact   seed=7"
    assert viewer.episode_caption("random", None) == "random   seed=none (unseeded)"


def test_record_episode_captions_every_frame_with_its_method_and_seed(monkeypatch):
    env = shuttle_v0.parallel_env(render_mode="rgb_array", max_cycles=3)
    frames = recorded_frames(monkeypatch, env, seed=4, method="nearest")
    expected = Viewer(env.config, caption="nearest   seed=4")
    env.reset(seed=4)
    np.testing.assert_array_equal(frames[0], expected.rgb_array(env.world))
    caption = frames[0][: viewer.TEXT_LINE]
    assert all(np.array_equal(frame[: viewer.TEXT_LINE], caption) for frame in frames)
    unnamed = recorded_frames(monkeypatch, env, seed=4)  # no method: "random" drives it
    env.reset(seed=4)
    np.testing.assert_array_equal(unnamed[0], Viewer(env.config, caption="random   seed=4").rgb_array(env.world))


def test_record_episode_refuses_a_bad_max_steps(tmp_path):
    env = shuttle_v0.parallel_env(render_mode="rgb_array")
    with pytest.raises(ValueError, match="max_steps"):
        record_episode(env, None, tmp_path / "x.gif", max_steps=-1)


@pytest.mark.parametrize(
    "mode, hidden, package",
    [
        ("rgb_array", "PIL", "pillow"),
        ("human", "PIL", "pillow"),
        ("human", "matplotlib", "matplotlib"),
    ],
)
def test_a_missing_render_package_names_the_extra_at_construction(monkeypatch, mode, hidden, package):
    monkeypatch.setitem(sys.modules, hidden, None)  # what an install without the extra looks like to import
    message = rf"render_mode='{mode}' needs {package}.*pip install 'masp\[render\]'"
    with pytest.raises(ModuleNotFoundError, match=message):
        shuttle_v0.parallel_env(render_mode=mode)
    with pytest.raises(ModuleNotFoundError, match=r"masp\[render\]"):
        Viewer(ShuttleConfig(render_mode=mode))


def test_without_pillow_ansi_and_rgb_free_envs_still_work_and_save_gif_names_the_extra(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "PIL", None)
    env = reset_env(render_mode="ansi")
    assert "t=0" in env.render()
    reset_env(render_mode=None).step({"shuttle_0": 0})
    with pytest.raises(ModuleNotFoundError, match=r"save_gif needs pillow.*pip install 'masp\[render\]'"):
        save_gif([np.zeros((4, 4, 3), np.uint8)], tmp_path / "x.gif")


def test_rgb_array_without_matplotlib_still_renders(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    assert reset_env(render_mode="rgb_array").render().dtype == np.uint8


def test_masp_render_captions_its_gif_with_the_method_and_the_seed(tmp_path, monkeypatch, capsys):
    from masp.cli import main

    captions, caption = [], viewer.episode_caption
    monkeypatch.setattr(
        viewer, "episode_caption", lambda method, seed: captions.append((method, seed)) or caption(method, seed)
    )
    out = tmp_path / "e.gif"
    assert main(["render", "--method", "nearest", "--seed", "3", "--env", "max_cycles=20", "--out", str(out)]) == 0
    assert captions == [("nearest", 3)]
