"""Pictures of an episode on a road network's map: an animated GIF (a frame every ``stride`` steps) and a still PNG.

What a frame shows, back to front: the streets (the network's edges, drawn once as the background), each
vehicle's route ahead (the network's shortest way from where it is to the stop its last action drove to),
the waiting requests' origins as discs from yellow (just requested) to red and larger (waited long), the onboard
passengers' destinations as crosses, and the vehicles as circles from pale (empty) to dark (every seat taken);
above the map the caption, the clock (hh:mm when the step length is known, else the step) and the counts; below
it the credit line (``masp.networks.osm.OSM_CREDIT`` for a network read from OpenStreetMap).

The world names only the node a vehicle inside an edge goes on to and the steps left until it is there, so the
recorder keeps each vehicle's last node, seen every step through ``play_episode``'s ``on_step``: inside an edge
that is the edge's source, and the vehicle is drawn along the edge by its progress (``point_along``).

The frames are drawn with matplotlib (the Agg canvas, no pyplot), the streets once: each frame restores that
background and draws only what moves. Their count and size are bounded and their memory estimated before the
episode starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from masp.core import validation
from masp.core.episode import Policy, play_episode
from masp.core.extras import require
from masp.core.outputs import atomic_write, check_output_file
from masp.envs.shuttle.types import WAITING
from masp.networks import RoadNetwork

MAP_FRAMES = validation.Limit(2_000, "frames of one map GIF")
MAP_SIDE = validation.Limit(4_096, "pixels along one side of a map picture")
MIN_SIDE = 160  # room for the caption, the legend and a map
BYTES_PER_PIXEL = 4  # a kept RGB frame (3), and Pillow's palette copy of it while the GIF is written (1)
DPI = 100
HEADER_PIXELS = 70  # above the map: the caption and status lines, then two rows of the legend
CREDIT_PIXELS = 22  # below it: the credit line

STREET = "#c8c8c8"
FRESH_REQUEST = np.array((1.0, 0.80, 0.0))  # yellow ...
LONG_WAIT = np.array((0.84, 0.10, 0.10))  # ... to red
REQUEST_SIZE = (14.0, 46.0)  # marker areas (points²) of a fresh request and of one that waited long
DESTINATION = "#6a3d9a"
LOAD_MAP = "Blues"  # vehicles from pale (empty) to dark (full)
LOAD_RANGE = (0.3, 1.0)  # of the colour map: an empty vehicle stays visible on white


@dataclass(frozen=True)
class MapOptions:
    """How a map episode is drawn: ``size`` (width, height) in pixels, a frame every ``stride`` steps at ``fps``,
    the clock from ``step_seconds`` (None: the step count) starting at ``start_hour``, the ``credit`` line (None:
    none), the ``caption`` above the map, and the still's step (None: the drawn frame with the most passengers
    waiting or riding)."""

    size: tuple[int, int] = (800, 800)
    stride: int = 1
    fps: float = 8.0
    step_seconds: float | None = None
    start_hour: float = 0.0
    credit: str | None = None
    caption: str = ""
    still_step: int | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.size, tuple | list) and len(self.size) == 2):
            validation.fail("size", "a (width, height) pair of pixels", self.size)
        for name, side in zip(("size width", "size height"), self.size):
            validation.integer(name, side, MIN_SIDE, MAP_SIDE)
        validation.integer("stride", self.stride, 1, validation.ROLLOUT_STEPS)
        validation.number("fps", self.fps, 0, 100, open_low=True)
        if self.step_seconds is not None:
            validation.number("step_seconds", self.step_seconds, 0, open_low=True)
        validation.number("start_hour", self.start_hour, 0, 24, open_high=True)
        validation.integer("still_step", self.still_step, 0, validation.ROLLOUT_STEPS, optional=True)


def frame_count(steps: int, stride: int) -> int:
    """The frames of an episode of up to ``steps`` steps: the reset's, every ``stride``-th step's, and the last's."""
    return 1 + steps // stride + (1 if steps % stride else 0)


def check_frames(steps: int, options: MapOptions) -> int:
    """The frames of an episode of up to ``steps`` steps, refused in one line past ``MAP_FRAMES`` or the memory
    limit (before anything is drawn)."""
    frames = frame_count(steps, options.stride)
    if frames > MAP_FRAMES.value:
        raise ValueError(
            f"stride={options.stride}: {steps} steps would draw {frames} map frames, more than masp's limit of "
            f"{MAP_FRAMES.value} ({MAP_FRAMES.counts}): raise stride"
        )
    width, height = options.size
    causes = {"stride": options.stride, "size": tuple(options.size), "steps": steps}
    validation.within_memory("the map GIF's frames", frames * width * height * BYTES_PER_PIXEL, causes)
    return frames


def episode_clock(env_options: dict) -> tuple[float, float] | None:
    """(step seconds, start hour) of an env given by ``parallel_env``'s keywords: those of its requests (a
    ``node_demand``, or its task's); None where its steps have no length (the grid, Poisson requests)."""
    from masp.envs.fleet.spec import task_demand

    demand = env_options.get("node_demand") or task_demand(env_options.get("task"))
    return None if demand is None else (demand.step_seconds, demand.start_hour)


def hour_label(hour: float) -> str:
    """``hour`` of the day as hh:mm, past midnight wrapped (25.5: 01:30)."""
    minute = round(hour * 60)
    return f"{minute // 60 % 24:02d}:{minute % 60:02d}"


def clock(t: int, step_seconds: float | None, start_hour: float = 0.0) -> str:
    """Step ``t`` as the time of day hh:mm (``start_hour`` at step 0), or ``t=...`` without a step length."""
    if step_seconds is None:
        return f"t={t}"
    return hour_label(math.floor(start_hour * 60 + t * step_seconds / 60) / 60)


def point_along(network: RoadNetwork, sources: Any, nodes: Any, steps_left: Any) -> np.ndarray:
    """[N, 2] where vehicles are: at ``nodes`` where ``steps_left`` is 0, else ``steps_left`` steps before the end
    of the edge ``sources -> nodes``, a share ``(tau - steps_left) / tau`` of its way from its source (the array
    core's rule). A vehicle whose source is unknown (-1) or no edge, is drawn at its node."""
    sources, nodes, left = (np.asarray(a, np.int64).ravel() for a in (sources, nodes, steps_left))
    points = network.coordinates[nodes].astype(float)
    v = network.num_nodes
    keys = network.sources.astype(np.int64) * v + network.targets  # sorted: the network's edge order
    inside = np.flatnonzero((left > 0) & (sources >= 0))
    wanted = sources[inside] * v + nodes[inside]
    found = np.minimum(np.searchsorted(keys, wanted), max(len(keys) - 1, 0))
    known = keys[found] == wanted if len(keys) else np.zeros(len(inside), bool)
    inside, found = inside[known], found[known]
    tau = network.times[found].astype(float)
    share = np.clip((tau - left[inside]) / tau, 0.0, 1.0)[:, None]
    start = network.coordinates[sources[inside]]
    points[inside] = start + share * (network.coordinates[nodes[inside]] - start)
    return points


class VehiclePlaces:
    """Each vehicle's last node, updated every step: the source of the edge it is inside, where it is inside one."""

    def __init__(self, network: RoadNetwork, vehicles: int) -> None:
        self.network = network
        self.last = np.full(vehicles, -1, np.int64)

    def update(self, vehicles: list) -> None:
        for i, vehicle in enumerate(vehicles):
            if vehicle.steps_left == 0:
                self.last[i] = vehicle.node

    def points(self, vehicles: list) -> np.ndarray:
        nodes = [vehicle.node for vehicle in vehicles]
        left = [vehicle.steps_left for vehicle in vehicles]
        return point_along(self.network, self.last, nodes, left)


def route_ahead(network: RoadNetwork, point: np.ndarray, node: int, target: int | None) -> np.ndarray:
    """[K, 2] the way from ``point`` (a vehicle on its way to ``node``) through the network's shortest path from
    ``node`` to ``target``; empty where there is no target or the vehicle is there."""
    if target is None or (target == node and np.allclose(point, network.coordinates[node])):
        return np.empty((0, 2))
    return np.vstack([point, network.coordinates[network.path(node, target)]])


class MapPainter:
    """Draws a network episode's frames as RGB arrays [H, W, 3] of ``options.size``."""

    def __init__(self, network: RoadNetwork, capacity: int, long_wait: int, options: MapOptions) -> None:
        from matplotlib import colormaps
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure

        self.network, self.capacity, self.long_wait, self.options = network, max(capacity, 1), long_wait, options
        width, height = options.size
        self.figure = Figure(figsize=(width / DPI, height / DPI), dpi=DPI)
        self.canvas = FigureCanvasAgg(self.figure)
        top, bottom = 1 - HEADER_PIXELS / height, CREDIT_PIXELS / height  # the header's and the credit's pixels
        ax = self.figure.add_axes((0.01, bottom, 0.98, top - bottom))
        ax.set_axis_off()
        xy = network.coordinates
        streets = np.stack([xy[network.sources], xy[network.targets]], 1)
        ax.add_collection(LineCollection(streets, colors=STREET, linewidths=0.7, zorder=1))
        span = np.ptp(xy, 0).max() if len(xy) > 1 else 1.0
        margin = 0.03 * (span or 1.0)
        ax.set_xlim(xy[:, 0].min() - margin, xy[:, 0].max() + margin)
        ax.set_ylim(xy[:, 1].min() - margin, xy[:, 1].max() + margin)
        ax.set_aspect("equal", adjustable="box")
        low, high = LOAD_RANGE
        self.load_colours = colormaps[LOAD_MAP](np.linspace(low, high, self.capacity + 1))
        self._legend(ax)
        self.ax = ax
        self.routes = ax.add_collection(LineCollection([], linewidths=1.3, alpha=0.6, zorder=2, animated=True))
        self.origins = ax.scatter([], [], edgecolors="#333333", linewidths=0.5, zorder=3, animated=True)
        self.destinations = ax.scatter([], [], marker="X", s=30, c=DESTINATION, alpha=0.8, zorder=4, animated=True)
        self.vehicles = ax.scatter([], [], s=64, edgecolors="black", linewidths=0.8, zorder=5, animated=True)
        self.header = self.figure.text(0.01, 1 - 6 / height, "", va="top", fontsize=9, animated=True)
        if options.credit:
            self.figure.text(0.99, 6 / height, options.credit, ha="right", va="bottom", fontsize=7, color="#555555")
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.figure.bbox)

    def _legend(self, ax) -> None:
        from matplotlib.lines import Line2D

        def marker(label: str, shape: str, colour, size: float = 7, edge: str = "black") -> Line2D:
            return Line2D([], [], ls="", marker=shape, ms=size, mfc=colour, mec=edge, label=label)

        handles = [
            marker("vehicle: empty", "o", self.load_colours[0]),
            marker(f"full ({self.capacity} seats)", "o", self.load_colours[-1]),
            marker("new request", "o", FRESH_REQUEST, 5, "#333333"),
            marker("request that waited long", "o", LONG_WAIT, 8, "#333333"),
            marker("onboard passenger's drop-off", "X", DESTINATION, 7, DESTINATION),
            Line2D([], [], color=self.load_colours[-1], alpha=0.6, label="route ahead"),
        ]
        self.figure.legend(
            handles=handles, loc="upper left", bbox_to_anchor=(0.0, 1 - 36 / self.options.size[1]), ncol=3,
            fontsize=7, frameon=False, handletextpad=0.3, columnspacing=1.0,
        )  # fmt: skip

    def frame(self, world: Any, points: np.ndarray) -> np.ndarray:
        """The picture of ``world`` (an ``EpisodeState`` on this network) with its vehicles at ``points`` [N, 2]."""
        vehicles, xy = world.shuttles, self.network.coordinates
        loads = [min(len(v.onboard), self.capacity) for v in vehicles]
        self.vehicles.set_offsets(points)
        self.vehicles.set_facecolor(self.load_colours[loads])
        routes = [route_ahead(self.network, p, v.node, v.target) for v, p in zip(vehicles, points)]
        kept = [i for i, route in enumerate(routes) if len(route)]
        self.routes.set_segments([routes[i] for i in kept])
        self.routes.set_color(self.load_colours[[loads[i] for i in kept]])
        waiting = sorted((world.t - p.request_time, p.origin) for p in world.waiting if p.status == WAITING)
        share = np.array([min(1.0, wait / self.long_wait) for wait, _ in waiting]).reshape(-1, 1)
        self.origins.set_offsets(xy[[origin for _, origin in waiting]].reshape(-1, 2))
        self.origins.set_facecolor(FRESH_REQUEST + share * (LONG_WAIT - FRESH_REQUEST))
        small, large = REQUEST_SIZE
        self.origins.set_sizes((small + share[:, 0] * (large - small)) if waiting else [])
        destinations = sorted({p.destination for v in vehicles for p in v.onboard})
        self.destinations.set_offsets(xy[destinations].reshape(-1, 2))
        onboard = sum(loads)
        status = f"{clock(world.t, self.options.step_seconds, self.options.start_hour)}   waiting {len(waiting)}"
        status += f"   onboard {onboard}   served {len(world.served)}"
        self.header.set_text(f"{self.options.caption}\n{status}" if self.options.caption else status)
        self.canvas.restore_region(self.background)
        for artist in (self.routes, self.origins, self.destinations, self.vehicles, self.header):
            self.figure.draw_artist(artist)
        self.canvas.blit(self.figure.bbox)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


@dataclass(frozen=True)
class MapEpisode:
    """What ``record_map`` drew: the GIF's frames, the still's step and picture, and the env's end-of-episode
    report (None where ``max_steps`` cut the episode short)."""

    frames: list[np.ndarray]
    still_step: int
    still: np.ndarray
    report: dict | None


def record_map(
    env: Any, policy: Policy, options: MapOptions, seed: int | None = None, max_steps: int | None = None
) -> MapEpisode:
    """Play one episode of ``env`` (on a road network: ``env.network``, its world's vehicles ``NetworkVehicle``s)
    with ``policy`` and draw it; the frame count and memory are checked first."""
    network = getattr(env, "network", None)
    if not isinstance(network, RoadNetwork):
        raise ValueError(f"record_map draws an env on a road network (env.network), got {type(env).__name__}")
    require("render", "drawing a map episode")
    validation.integer("max_steps", max_steps, 0, validation.ROLLOUT_STEPS, optional=True)
    config = env.config
    steps = config.max_cycles if max_steps is None else min(max_steps, config.max_cycles)
    check_frames(steps, options)
    long_wait = config.max_wait or max(1, int(network.travel_times.max()))  # the abandonment limit, or a crossing
    painter = MapPainter(network, config.capacity, long_wait, options)
    places = VehiclePlaces(network, config.n_shuttles)
    frames, stills = [], {}

    def draw(final: bool) -> None:
        world = env.world
        places.update(world.shuttles)
        on_stride = world.t % options.stride == 0
        if not (on_stride or final or world.t == options.still_step):
            return
        picture = painter.frame(world, places.points(world.shuttles))
        busy = len(world.waiting) + sum(len(v.onboard) for v in world.shuttles)
        if on_stride or final:
            frames.append(picture)
        if world.t == options.still_step or (options.still_step is None and busy > stills.get("busy", -1)):
            stills.update(busy=busy, step=world.t, picture=picture)
        stills["last"] = (world.t, picture)

    result = play_episode(
        env, policy, seed=seed, max_steps=max_steps,
        on_reset=lambda observations, infos: draw(False),
        on_step=lambda step: draw(not env.agents or step.t + 1 == steps),
    )  # fmt: skip
    step, still = (stills["step"], stills["picture"]) if "picture" in stills else stills["last"]
    return MapEpisode(frames, step, still, result.report if result.finished else None)


def map_options(env_options: dict, method: str, seed: int | None, **given: Any) -> MapOptions:
    """The ``MapOptions`` of an env given by ``parallel_env``'s keywords: captioned with ``method`` and ``seed``,
    the clock from the step length and start hour of its requests (a ``node_demand``, or its task's), its task's
    credit line unless ``given`` names one, and the ``given`` options."""
    from masp.envs.shuttle.tasks import TASKS
    from masp.envs.shuttle.viewer import episode_caption

    clock = episode_clock(env_options)
    clock_options = {} if clock is None else dict(zip(("step_seconds", "start_hour"), clock))
    task = TASKS.get(env_options.get("task"))
    if given.get("credit") is None and task is not None:  # a task's map data says whom to credit
        given["credit"] = task.credit
    return MapOptions(caption=episode_caption(method, seed), **{**clock_options, **given})


def write_map_episode(
    env: Any,
    policy: Policy,
    gif: str | Path,
    options: MapOptions,
    seed: int | None = None,
    max_steps: int | None = None,
) -> MapEpisode:
    """``record_map``, written as the GIF ``gif`` and the still beside it (the same name, ``.png``). Both are
    checked before the episode and written to temporary files first: a failure leaves neither new one."""
    from PIL import Image

    from masp.envs.shuttle.viewer import save_gif

    gif = check_output_file(gif, (".gif",), what="GIF file")
    png = gif.with_suffix(".png")
    drawn = record_map(env, policy, options, seed=seed, max_steps=max_steps)

    def write_both(tmp: Path) -> None:
        save_gif(drawn.frames, tmp, fps=options.fps)
        atomic_write(png, lambda still: Image.fromarray(drawn.still).save(still, format="PNG", optimize=True))

    atomic_write(gif, write_both)
    return drawn


def write_method_map(
    env_kwargs: dict, method: str, gif: str | Path, seed: int | None = None, same_env: bool = False, **given: Any
) -> MapEpisode:
    """The map (GIF and still) of the online ``method``'s episode ``seed`` in the env the evaluator drives it in
    over ``env_kwargs`` (``same_env``: exactly ``env_kwargs``); ``given``: ``MapOptions`` fields (``stride``, ...)."""
    from masp.envs import shuttle_v0

    from .methods import ONLINE, MethodSpec, method_env

    spec = MethodSpec.parse(method)
    if spec.name not in ONLINE:
        raise ValueError(f"a map needs an online method (one that drives the env), got {spec.name!r}")
    overrides = {} if same_env else method_env(spec, on_network=True)
    env = shuttle_v0.parallel_env(**{**env_kwargs, **overrides})
    policy = ONLINE[spec.name][0](spec.options)
    return write_map_episode(env, policy, gif, map_options(env_kwargs, method, seed, **given), seed=seed)
