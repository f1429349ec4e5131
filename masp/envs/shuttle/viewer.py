"""Pictures of a shuttle episode: RGB frames drawn with numpy, a matplotlib window, a text grid, GIFs.

The RGB frame is painted straight into a numpy array (no matplotlib figure per step), so recording
an episode costs little more than playing it. Cell (0, 0) is bottom-left and y grows upward, as in
the environment. Above the grid a dark strip carries the caption (the method and seed, when the caller
names them) and the clock and passenger counts, and a light band the legend of the symbols.

What a frame shows, back to front: each shuttle's guidance (the cells it may enter next) tinted in
its colour, grid lines, waiting passengers' origins as discs from yellow (just requested) to red
(waited long), onboard passengers' destinations as square rings in their shuttle's colour, and the
shuttles as triangles pointing where they head, with a bar under each showing its load.
"""

from __future__ import annotations

import colorsys
import functools
import importlib.util
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from masp.core.episode import Policy, RandomPolicy, play_episode

from .config import ShuttleConfig
from .types import WAITING, EpisodeState, Passenger, Shuttle

MAX_IMAGE_SIDE = 800  # the grid's longer side in pixels, up to the cell size limits below
MIN_CELL, MAX_CELL = 4, 64
TEXT_LINE = 18  # pixels per line of the header strip and per row of the legend band
SYMBOL = 12  # side of a legend symbol in pixels
TINT_ALPHA = 0.18  # guidance tint of a cell allowed to one shuttle ...
MAX_TINT = 0.4  # ... and at most, however many allow it

BACKGROUND = (255, 255, 255)
GRID_LINE = (205, 205, 205)
HEADER_BACKGROUND = (45, 45, 45)
HEADER_TEXT = (240, 240, 240)
LEGEND_BACKGROUND = (242, 242, 242)
LEGEND_TEXT = (50, 50, 50)
FRESH_REQUEST = np.array((255, 205, 0), float)  # yellow ...
LONG_WAIT = np.array((215, 25, 25), float)  # ... to red
OUTLINE = (60, 60, 60)
LOAD_EMPTY = (215, 215, 215)
LOAD_FULL = (30, 30, 30)
# matplotlib's tab10, so a few shuttles look as they would in a matplotlib plot
TAB10 = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)
HEADING_GLYPHS = "^>v<"  # north, east, south, west

# The optional packages each render mode draws with (import name: pip name); "ansi" needs none.
RENDER_PACKAGES = {"human": {"PIL": "pillow", "matplotlib": "matplotlib"}, "rgb_array": {"PIL": "pillow"}, "ansi": {}}


def missing_render_packages(mode: str) -> list[str]:
    """The import names of ``mode``'s packages that are not installed (looked up, not imported)."""
    return [module for module in RENDER_PACKAGES[mode] if importlib.util.find_spec(module) is None]


def installed_render_modes() -> list[str]:
    """The render modes this install can draw: what the env's metadata advertises, so that Gymnasium's
    ``check_env`` and PettingZoo's ``render_test``, which try every advertised mode, pass on the core install."""
    return [mode for mode in RENDER_PACKAGES if not missing_render_packages(mode)]


def require_render_packages(mode: str, purpose: str) -> None:
    """Fail before drawing, naming the extra that installs them, if ``mode``'s packages are missing."""
    missing = missing_render_packages(mode)
    if missing:
        packages = " and ".join(RENDER_PACKAGES[mode][module] for module in missing)
        raise ModuleNotFoundError(
            f"{purpose} needs {packages}, which is not installed: pip install 'masp[render]'", name=missing[0]
        )


def shuttle_colours(n: int) -> list[tuple[int, int, int]]:
    """``n`` distinct colours: tab10, then hues a golden-ratio step apart (never two alike in a row)."""
    colours = list(TAB10[:n])
    for i in range(len(colours), n):
        hue = (i * 0.618033988749895) % 1.0
        r, g, b = colorsys.hsv_to_rgb(hue, 0.75, 0.85)
        colours.append((round(r * 255), round(g * 255), round(b * 255)))
    return colours


def cell_size(grid_size: tuple[int, int]) -> int:
    return max(MIN_CELL, min(MAX_CELL, MAX_IMAGE_SIDE // max(grid_size)))


def waiting_passengers(state: EpisodeState) -> list[Passenger]:
    # The published env's duplicate arrivals leave ghosts (already onboard) in the waiting list.
    return [p for p in state.waiting if p.status == WAITING]


def status_line(state: EpisodeState) -> str:
    onboard = sum(len(s.onboard) for s in state.shuttles)
    return f"t={state.t}  waiting={len(waiting_passengers(state))}  onboard={onboard}  served={len(state.served)}"


def episode_caption(method: str, seed: int | None) -> str:
    """The caption of a recorded episode's frames: what drove it and the seed that replays it."""
    return f"{method}   seed={seed if seed is not None else 'none (unseeded)'}"


# -- shapes: boolean masks, cached per size ------------------------------------------------------
@functools.cache
def triangle_mask(size: int, heading: int) -> np.ndarray:
    """A ``size`` x ``size`` mask of a triangle pointing north, turned clockwise ``heading`` times."""
    if size < 5:  # too few pixels for a recognisable triangle
        return np.ones((size, size), bool)
    margin = 0.1 * size
    centres = np.arange(size) + 0.5
    row, col = np.meshgrid(centres, centres, indexing="ij")
    # Apex at the top centre, base along the bottom; a pixel is inside when below both slanted edges.
    half_width = (row - margin) / (size - 2 * margin) * (size / 2 - margin)
    mask = (row >= margin) & (row <= size - margin) & (np.abs(col - size / 2) <= half_width)
    return np.rot90(mask, k=-heading)


@functools.cache
def disc_mask(size: int) -> np.ndarray:
    centres = np.arange(size) + 0.5 - size / 2
    return centres[:, None] ** 2 + centres[None, :] ** 2 <= (size / 2) ** 2


@functools.cache
def ring_mask(size: int, thickness: int) -> np.ndarray:
    mask = np.ones((size, size), bool)
    mask[thickness : size - thickness, thickness : size - thickness] = False
    return mask


def legend_tile(*layers: tuple[np.ndarray, Any]) -> np.ndarray:
    """A legend symbol: each (mask, colour) layer painted centred, in order, on the legend's background."""
    tile = np.empty((SYMBOL, SYMBOL, 3), np.uint8)
    tile[:] = LEGEND_BACKGROUND
    for mask, colour in layers:
        row, col = (SYMBOL - mask.shape[0]) // 2, (SYMBOL - mask.shape[1]) // 2
        tile[row : row + mask.shape[0], col : col + mask.shape[1]][mask] = colour
    return tile


class Viewer:
    """Renders :class:`EpisodeState` of one config as "rgb_array", "human" or "ansi".

    ``caption`` (e.g. :func:`episode_caption`'s method and seed) heads every RGB frame, above the status line.
    """

    def __init__(self, config: ShuttleConfig, fps: int = 4, caption: str = "") -> None:
        if config.render_mode is not None:
            require_render_packages(config.render_mode, f"render_mode={config.render_mode!r}")
        self.config = config
        self.fps = fps
        self.caption = caption
        self.width, self.height = config.grid_size
        self.cell = cell_size(config.grid_size)
        self.colours = shuttle_colours(config.n_shuttles)
        self.header = TEXT_LINE * (2 if caption else 1)
        # A wait this long is drawn fully red: the abandonment limit if there is one, else the time
        # to cross the grid, beyond which a request has clearly been neglected.
        self.long_wait = config.max_wait or (self.width + self.height)
        self._font = None
        self._figure = None
        self._image = None

    def render(self, state: EpisodeState, mode: str) -> np.ndarray | str | None:
        if mode == "rgb_array":
            return self.rgb_array(state)
        if mode == "ansi":
            return self.ansi(state)
        if mode == "human":
            self.show(self.rgb_array(state))
            return None
        raise ValueError(f"render mode must be 'rgb_array', 'human' or 'ansi', got {mode!r}")

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = self._image = None

    # -- rgb_array -----------------------------------------------------------------------------
    def rgb_array(self, state: EpisodeState) -> np.ndarray:
        legend = self._legend
        top = self.header + legend.shape[0]
        image = np.empty((top + self.height * self.cell + 1, self.width * self.cell + 1, 3), np.uint8)
        image[: self.header] = HEADER_BACKGROUND
        lines = [self.caption, status_line(state)] if self.caption else [status_line(state)]
        self._draw_text(
            image[: self.header], [(6, 2 + TEXT_LINE * i, line) for i, line in enumerate(lines)], HEADER_TEXT
        )
        image[self.header : top] = legend
        body = image[top:]
        body[:-1, :-1] = self._guidance_layer(state.shuttles)
        body[:: self.cell, :] = GRID_LINE
        body[:, :: self.cell] = GRID_LINE
        self._draw_origins(body, waiting_passengers(state), state.t)
        self._draw_destinations(body, state.shuttles)
        self._draw_shuttles(body, state.shuttles)
        return image

    def _guidance_layer(self, shuttles: list[Shuttle]) -> np.ndarray:
        """The grid at one pixel per cell, tinted, then scaled up to the cell size.

        A cell allowed to several shuttles takes their mean colour, a little stronger per shuttle
        but capped, so a crowded fleet does not paint the grid over.
        """
        colour_sum = np.zeros((self.height, self.width, 3))
        count = np.zeros((self.height, self.width))
        for shuttle in shuttles:
            # Unrestricted guidance allows every cell; tinting the whole grid would only hide the rest.
            if shuttle.guidance.unrestricted or not shuttle.guidance.rects:
                continue
            allowed = np.zeros((self.height, self.width), bool)
            for x0, x1, y0, y1 in shuttle.guidance.rects:
                allowed[self.height - 1 - y1 : self.height - y0, x0 : x1 + 1] = True
            colour_sum[allowed] += self.colours[shuttle.index]
            count[allowed] += 1
        layer = np.empty((self.height, self.width, 3))
        layer[:] = BACKGROUND
        tinted = count > 0
        mean = colour_sum[tinted] / count[tinted, None]
        alpha = np.minimum(MAX_TINT, TINT_ALPHA * count[tinted])[:, None]
        layer[tinted] += alpha * (mean - layer[tinted])
        layer = layer.round().astype(np.uint8)
        return np.repeat(np.repeat(layer, self.cell, axis=0), self.cell, axis=1)

    def _cell_origin(self, x: int, y: int) -> tuple[int, int]:
        """Top-left pixel (row, column) of a cell's interior, inside the grid lines, in the grid body."""
        return (self.height - 1 - y) * self.cell + 1, x * self.cell + 1

    def _stamp(self, body: np.ndarray, mask: np.ndarray, row: int, col: int, colour) -> None:
        body[row : row + mask.shape[0], col : col + mask.shape[1]][mask] = colour

    def _stamp_centred(self, body: np.ndarray, mask: np.ndarray, cell: tuple[int, int], colour) -> None:
        row, col = self._cell_origin(*cell)
        offset = (self.cell - 1 - mask.shape[0]) // 2
        self._stamp(body, mask, row + offset, col + offset, colour)

    def _draw_origins(self, body: np.ndarray, waiting: list[Passenger], now: int) -> None:
        # Several requests from one cell share a disc, coloured by the one that has waited longest.
        longest: dict[tuple[int, int], int] = {}
        for p in waiting:
            longest[p.origin] = max(longest.get(p.origin, 0), now - p.request_time)
        size = max(1, round(0.5 * (self.cell - 1)))
        outline, disc = disc_mask(size), disc_mask(max(1, size - 2))
        for cell, wait in longest.items():
            share = min(1.0, wait / self.long_wait)
            colour = (FRESH_REQUEST + share * (LONG_WAIT - FRESH_REQUEST)).round()
            # A dark rim keeps a fresh (yellow) request visible on white and on pale tints.
            if size >= 6:
                self._stamp_centred(body, outline, cell, OUTLINE)
            self._stamp_centred(body, disc, cell, colour)

    def _draw_destinations(self, body: np.ndarray, shuttles: list[Shuttle]) -> None:
        size = max(1, self.cell - 1 - 2 * max(1, self.cell // 16))
        ring = ring_mask(size, max(1, self.cell // 16))
        for shuttle in shuttles:
            for cell in {p.destination for p in shuttle.onboard}:
                self._stamp_centred(body, ring, cell, self.colours[shuttle.index])

    def _draw_shuttles(self, body: np.ndarray, shuttles: list[Shuttle]) -> None:
        by_cell: dict[tuple[int, int], list[Shuttle]] = defaultdict(list)
        for shuttle in shuttles:
            by_cell[shuttle.cell].append(shuttle)
        inner = self.cell - 1
        for cell, group in by_cell.items():
            # Shuttles sharing a cell (all start at the centre by default) split it into a square
            # of slots; beyond one pixel per slot the extra ones overlap.
            side = min(math.ceil(math.sqrt(len(group))), inner)
            slot = inner // side
            row0, col0 = self._cell_origin(*cell)
            row0 += (inner - side * slot) // 2
            col0 += (inner - side * slot) // 2
            for j, shuttle in enumerate(group):
                k = j % (side * side)
                self._draw_shuttle(body, shuttle, slot, row0 + k // side * slot, col0 + k % side * slot)

    def _draw_shuttle(self, body: np.ndarray, shuttle: Shuttle, size: int, row: int, col: int) -> None:
        """A triangle in the top of a ``size`` box, and a load bar along its bottom when there is room."""
        colour = self.colours[shuttle.index]
        bar = max(2, size // 8) if size >= 10 else 0
        triangle = size - bar - (1 if bar else 0)  # one pixel between triangle and bar
        offset = (size - triangle) // 2
        self._stamp(body, triangle_mask(triangle, shuttle.heading), row, col + offset, colour)
        if bar:
            full = round((size - 2) * len(shuttle.onboard) / self.config.capacity)
            bar_row = row + size - bar
            body[bar_row : bar_row + bar, col + 1 : col + size - 1] = LOAD_EMPTY
            body[bar_row : bar_row + bar, col + 1 : col + 1 + full] = LOAD_FULL

    @property
    def font(self):
        from PIL import ImageFont  # pillow only when someone renders

        if self._font is None:
            self._font = ImageFont.load_default(size=13)
        return self._font

    def _draw_text(self, strip: np.ndarray, texts: list[tuple[int, int, str]], colour) -> None:
        """Write each (x, y, text) into ``strip`` in place."""
        from PIL import Image, ImageDraw

        picture = Image.fromarray(strip)
        draw = ImageDraw.Draw(picture)
        for x, y, text in texts:
            draw.text((x, y), text, fill=colour, font=self.font)
        strip[:] = np.asarray(picture)

    # -- the legend ----------------------------------------------------------------------------
    def _legend_symbols(self) -> list[tuple[np.ndarray, str]]:
        """Each symbol of a frame as a small RGB picture, in shuttle 0's colour, with what it means."""
        colour = self.colours[0]
        load = legend_tile((np.ones((4, SYMBOL), bool), LOAD_EMPTY))
        load[4:8, : SYMBOL // 2] = LOAD_FULL
        tint = np.array(BACKGROUND) + TINT_ALPHA * (np.array(colour) - np.array(BACKGROUND))
        guidance = legend_tile((np.ones((SYMBOL, SYMBOL), bool), tint.round()), (ring_mask(SYMBOL, 1), GRID_LINE))
        fresh, long_wait = (
            legend_tile((disc_mask(SYMBOL), OUTLINE), (disc_mask(SYMBOL - 2), fill.round()))
            for fill in (FRESH_REQUEST, LONG_WAIT)
        )
        return [
            (legend_tile((triangle_mask(SYMBOL, 0), colour)), "shuttle, pointing where it heads"),
            (load, "its load (dark: seats taken)"),
            (legend_tile((ring_mask(SYMBOL, 2), colour)), "its passengers' drop-offs"),
            (guidance, "cells its guidance allows"),
            (fresh, "new request"),
            (long_wait, "request that waited long"),
        ]

    @functools.cached_property
    def _legend(self) -> np.ndarray:
        """The legend band, the same for every frame of this viewer: drawn once, copied into each."""
        width = self.width * self.cell + 1
        symbols = self._legend_symbols()
        places, x, row = [], 6, 0
        for _, label in symbols:  # left to right, a new row when the next entry would not fit
            entry = SYMBOL + 4 + round(self.font.getlength(label))
            if x > 6 and x + entry > width - 6:
                x, row = 6, row + 1
            places.append((row, x))
            x += entry + 14
        band = np.empty((TEXT_LINE * (row + 1), width, 3), np.uint8)
        band[:] = LEGEND_BACKGROUND
        texts = []
        for (tile, label), (row, x) in zip(symbols, places):
            top = row * TEXT_LINE + (TEXT_LINE - SYMBOL) // 2
            band[top : top + SYMBOL, x : x + SYMBOL] = tile
            texts.append((x + SYMBOL + 4, row * TEXT_LINE + 2, label))
        self._draw_text(band, texts, LEGEND_TEXT)
        return band

    # -- human ---------------------------------------------------------------------------------
    def show(self, frame: np.ndarray) -> None:
        """Show ``frame`` in one reused matplotlib window; without a GUI backend it only draws."""
        import matplotlib.pyplot as plt

        if self._figure is None or not plt.fignum_exists(self._figure.number):
            height, width = frame.shape[:2]
            # No figure label: pyplot would hand two viewers sharing one label the same figure.
            self._figure = plt.figure(figsize=(width / 100, height / 100), dpi=100)
            self._figure.canvas.manager.set_window_title("shuttle_v0")
            axes = self._figure.add_axes((0, 0, 1, 1))
            axes.set_axis_off()
            self._image = axes.imshow(frame, interpolation="nearest")
        else:
            self._image.set_data(frame)
        canvas = self._figure.canvas
        if canvas.required_interactive_framework is None:  # Agg & co.: no window to show or wait on
            canvas.draw()
            return
        plt.figure(self._figure.number)  # plt.pause shows and refreshes the current figure
        plt.pause(1 / self.fps)

    # -- ansi ----------------------------------------------------------------------------------
    def ansi(self, state: EpisodeState) -> str:
        """Rows from y = h-1 down to 0: '.' empty, 'o' waiting origin, 1-9 (or '*' for more)
        destinations of onboard passengers, ^ > v < a shuttle's heading; then the status line."""
        rows = [["."] * self.width for _ in range(self.height)]

        def put(cell: tuple[int, int], glyph: str) -> None:
            rows[self.height - 1 - cell[1]][cell[0]] = glyph

        for p in waiting_passengers(state):
            put(p.origin, "o")
        destinations: dict[tuple[int, int], int] = defaultdict(int)
        for shuttle in state.shuttles:
            for p in shuttle.onboard:
                destinations[p.destination] += 1
        for cell, count in destinations.items():
            put(cell, str(count) if count < 10 else "*")
        for shuttle in state.shuttles:
            put(shuttle.cell, HEADING_GLYPHS[shuttle.heading])
        return "\n".join("".join(row) for row in rows) + "\n" + status_line(state)


# -- recording -----------------------------------------------------------------------------------
def save_gif(frames: list[np.ndarray], path: str | Path, fps: float = 4) -> Path:
    """Write RGB uint8 frames of one shape as an animated GIF that loops forever.

    Pillow merges a frame identical to the one before it into that one (its duration added), so a
    GIF may hold fewer frames than given while playing just as long.
    """
    require_render_packages("rgb_array", "save_gif")
    from PIL import Image

    frames = list(frames)
    if not frames:
        raise ValueError("save_gif needs at least one frame")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    first = np.asarray(frames[0])
    if first.ndim != 3 or first.shape[2] != 3:
        raise ValueError(f"frames must be H x W x 3 RGB arrays, frame 0 has shape {first.shape}")
    images = []
    for i, frame in enumerate(frames):
        frame = np.asarray(frame)
        if frame.shape != first.shape:
            raise ValueError(f"frame {i} has shape {frame.shape}, frame 0 has {first.shape}")
        if frame.dtype != np.uint8:
            raise ValueError(f"frames must be uint8, frame {i} is {frame.dtype}")
        images.append(Image.fromarray(frame))
    path = Path(path)
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return path


def record_episode(
    env: Any,
    policy: Policy | None,
    path: str | Path,
    seed: int | None = None,
    max_steps: int | None = None,
    method: str | None = None,
) -> dict | None:
    """Play one episode of a shuttle env with ``policy`` (the contract of ``masp.core.episode``; None: uniform
    random actions seeded from ``seed``) and save its frames, the reset one first, as a GIF.

    Every frame is captioned with ``method`` (default: "random", or the policy's class name) and ``seed``, so
    a GIF says what it shows and how to replay it. The frames are drawn from the env's state whatever its
    ``render_mode``. Returns the env's end-of-episode report (``infos[agent]["episode"]`` of the first
    agent), or None if ``max_steps`` cut the episode short.
    """
    if not isinstance(getattr(env, "config", None), ShuttleConfig):
        raise ValueError(f"record_episode draws a shuttle env (shuttle_v0.parallel_env), got {type(env).__name__}")
    require_render_packages("rgb_array", "record_episode")
    if method is None:
        method = "random" if policy is None else type(policy).__name__
    viewer = Viewer(env.config, caption=episode_caption(method, seed))
    frames: list[np.ndarray] = []
    result = play_episode(
        env,
        policy or RandomPolicy(),
        seed=seed,
        max_steps=max_steps,
        on_reset=lambda observations, infos: frames.append(viewer.rgb_array(env.world)),
        on_step=lambda step: frames.append(viewer.rgb_array(env.world)),
    )
    save_gif(frames, path, fps=env.metadata.get("render_fps", 4))
    return result.report if result.finished else None
