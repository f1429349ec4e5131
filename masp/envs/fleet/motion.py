"""Where one step toward a stop takes a vehicle: the table ``next_position[position, target]``.

A position is a cell and a heading, ``cell * 4 + heading`` (a cell is ``x + width * y``, the node of
``masp.networks.grid``; headings 0 north, 1 east, 2 south, 3 west); a target is a cell. The table holds the
position after one step toward the target under the per-object env's steering rule with the guidance off
(``masp/envs/shuttle/steering.py``: stay on arrival, no U-turn, a move on the way first, forward first on ties)
and its move (a turn that would leave the grid turns in place). It is computed once per grid for every pair,
so that stepping every vehicle of every copy is one fancy index; a road network can supply a table of the
same shape. ``tests/test_fleet_core.py`` checks it against ``steer`` and ``move`` on every pair.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from masp.core import validation

from ..shuttle.types import FORWARD

HEADINGS = 4
_FORWARD = np.array(FORWARD)
_TURNS = (0, -1, 1)  # forward, left, right: the heading change of each of the three heading actions
_BYTES_PER_PAIR = 200  # the table and the int64 intermediates its rule is evaluated with, per (position, target)


@dataclass(frozen=True)
class Motion:
    width: int
    height: int
    next_position: np.ndarray  # [positions = cells * 4, cells] int32, read-only


def grid_motion(width: int, height: int) -> Motion:
    """The motion table of the ``width`` x ``height`` grid (cached: one per grid size)."""
    pairs = 4 * (width * height) ** 2
    validation.within_memory(
        "the stop-action motion table of the grid", _BYTES_PER_PAIR * pairs, {"env.grid_size": (width, height)}
    )
    return _grid_motion(width, height)


@functools.cache
def _grid_motion(width: int, height: int) -> Motion:
    cells = width * height
    position = np.arange(cells * HEADINGS)[:, None]
    cell, heading = position // HEADINGS, position % HEADINGS
    x, y = cell % width, cell // width
    target = np.arange(cells)[None, :]
    tx, ty = target % width, target // width

    def steps_to_reach(cx, cy, h):  # steering.steps_to_reach on arrays: a target straight behind costs 2 more
        dx, dy = tx - cx, ty - cy
        distance = np.abs(dx) + np.abs(dy)
        ahead = dx * _FORWARD[h, 0] + dy * _FORWARD[h, 1]
        return distance + 2 * ((distance > 0) & (ahead == -distance))

    eta_now = steps_to_reach(x, y, heading)
    headings, inside, etas = [], [], []
    for turn in _TURNS:  # the three heading actions (a loop over actions, not over vehicles)
        h = (heading + turn) % HEADINGS
        nx, ny = x + _FORWARD[h, 0], y + _FORWARD[h, 1]
        on_grid = (nx >= 0) & (nx < width) & (ny >= 0) & (ny < height)
        moved = steps_to_reach(np.where(on_grid, nx, x), np.where(on_grid, ny, y), h)
        headings.append(np.broadcast_to(h, eta_now.shape))
        inside.append(np.broadcast_to(on_grid, eta_now.shape))
        etas.append(1 + moved)
    headings, inside, etas = np.stack(headings), np.stack(inside), np.stack(etas)  # [3, positions, cells]

    on_the_way = inside & (etas <= eta_now)
    shortest = np.argmin(np.where(inside, etas, np.iinfo(etas.dtype).max), axis=0)  # min((eta, action))
    action = np.where(on_the_way.any(0), np.argmax(on_the_way, axis=0), shortest)
    # Nothing moves: turn (left or right, the lower eta, left on ties), the first half of a U-turn.
    action = np.where(inside.any(0), action, np.where(etas[1] <= etas[2], 1, 2))

    chosen_heading = np.take_along_axis(headings, action[None], 0)[0]
    enters = np.take_along_axis(inside, action[None], 0)[0]
    nx = np.where(enters, x + _FORWARD[chosen_heading, 0], x)
    ny = np.where(enters, y + _FORWARD[chosen_heading, 1], y)
    after = (nx + width * ny) * HEADINGS + chosen_heading
    after = np.where(cell == target, position, after)  # arrived: the stay action
    table = after.astype(np.int32)
    table.setflags(write=False)
    return Motion(width, height, table)
