"""The path follower: heading actions that take a shuttle to a cell under the env's rules.

No U-turn (reversing costs a turn that moves sideways or, when blocked, a turn in place) and, when
the guidance is on, only the moves it allows. Planners steer with it, and so does the env itself
when its actions name stops (``action_mode="stop"``).
"""

from __future__ import annotations

from .config import ShuttleConfig
from .dynamics import FORWARD_ACTION, STAY_ACTION, target_cell
from .types import FORWARD, Cell, Guidance, Shuttle


def steps_to_reach(cell: Cell, heading: int, target: Cell) -> int:
    """Steps a shuttle at ``cell`` facing ``heading`` needs to reach ``target`` on an open grid.

    Forward, left+forward and right+forward each move one cell, so any target not straight behind
    is reached in its Manhattan distance; straight behind costs two extra steps to turn round.
    """
    dx, dy = target[0] - cell[0], target[1] - cell[1]
    distance = abs(dx) + abs(dy)
    fx, fy = FORWARD[heading]
    ahead = dx * fx + dy * fy  # displacement along the heading
    if distance > 0 and ahead < 0 and ahead == -distance:
        return distance + 2
    return distance


def steer(shuttle: Shuttle, target: Cell, cfg: ShuttleConfig) -> int:
    """A heading action on a shortest way to ``target``, forward first on ties.

    Under the paper's guidance a shuttle may only approach the guidance's own targets. If
    ``target`` is neither of them, the shuttle follows the guidance as the guided policy does (first
    moving action): mixing moves toward ``target`` with moves the guidance forces can cycle forever.
    When nothing moves, it turns on the spot toward the side that sets up its U-turn.
    """
    w, h = cfg.grid_size
    if shuttle.cell == target and cfg.stay_action:
        return STAY_ACTION
    guide = shuttle.guidance
    follow_guidance = cfg.guidance == "paper" and not guide.unrestricted and target not in guidance_cells(guide)
    eta_now = steps_to_reach(shuttle.cell, shuttle.heading, target)
    moving, turning = [], []
    for action in range(3):
        heading, (nx, ny) = target_cell(shuttle, action)
        if 0 <= nx < w and 0 <= ny < h and guide.allows(nx, ny):
            moving.append((1 + steps_to_reach((nx, ny), heading, target), action))
        else:
            turning.append((1 + steps_to_reach(shuttle.cell, heading, target), action))
    if not moving:  # forward would be a no-op: turn, which is the first half of a U-turn
        return min((eta, a) for eta, a in turning if a != FORWARD_ACTION)[1]
    if follow_guidance:
        return moving[0][1]
    on_the_way = [a for eta, a in moving if eta <= eta_now]
    if on_the_way:
        return on_the_way[0]
    return min(moving)[1]


def guidance_cells(guide: Guidance) -> tuple[Cell, ...]:
    cells = []
    if guide.pickup_target is not None:
        cells.append(guide.pickup_target.origin)
    if guide.dropoff_target is not None:
        cells.append(guide.dropoff_target.destination)
    return tuple(cells)
