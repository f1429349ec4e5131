"""What each shuttle observes, the global state for centralized critics, and action masks.

"paper" is the published 11-float view (docs/published-env.md); "full" lists the shuttle's own state, its onboard
requests, the nearest waiting requests and the other shuttles, enough to plan with. ``state()`` is
one fixed-size vector of the whole world for a centralized critic. With ``action_mode="stop"`` the
actions name the stops the "full" observation lists (``stop_targets``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from .dynamics import STAY_ACTION, target_cell
from .guidance import dropoff_target, pickup_target
from .types import FORWARD, WAITING, Cell, EpisodeState, Passenger, Shuttle

if TYPE_CHECKING:  # the config imports this module's sizes, so only its type is named here
    from .config import ShuttleConfig

PAPER_OBS_SIZE = 11
OWN_FEATURES = 8  # x, y, heading one-hot (4), load, time
ONBOARD_FEATURES = 4  # present, dx, dy to destination, ride time
WAITING_FEATURES = 6  # present, dx, dy to origin, trip dx, dy, wait time
OTHER_FEATURES = 3  # dx, dy, load
OTHER_ONBOARD_FEATURES = 3  # present, dx, dy from the observer to one of another shuttle's destinations
OTHER_TARGET_FEATURES = 3  # present, dx, dy from the observer to the stop another shuttle last drove to
STATE_SHUTTLE_FEATURES = 7  # x, y, heading one-hot (4), load
STATE_WAITING_FEATURES = 6  # present, origin x, y, destination x, y, wait time
STATE_ONBOARD_FEATURES = 4  # present, destination x, y, ride time
STATE_FUTURE_FEATURES = 6  # present, steps until requested, origin x, y, destination x, y


def observation_size(config: ShuttleConfig) -> int:
    if config.observation == "paper":
        return PAPER_OBS_SIZE
    return (
        OWN_FEATURES
        + ONBOARD_FEATURES * config.max_onboard_observed
        + WAITING_FEATURES * config.max_waiting_observed
        + (
            OTHER_FEATURES
            + OTHER_ONBOARD_FEATURES * config.other_onboard_observed
            + OTHER_TARGET_FEATURES * config.other_targets_observed
        )
        * (config.n_shuttles - 1)
    )


def observation_space(config: ShuttleConfig) -> spaces.Space:
    low = 0.0 if config.observation == "paper" else -1.0
    box = spaces.Box(low, 1.0, (observation_size(config),), np.float32)
    if not config.action_masks:
        return box
    return spaces.Dict({"observation": box, "action_mask": spaces.Box(0, 1, (config.n_actions,), np.int8)})


def state_size(config: ShuttleConfig) -> int:
    n = config.n_shuttles
    return (
        1
        + STATE_SHUTTLE_FEATURES * n
        + STATE_WAITING_FEATURES * config.max_waiting_observed
        + STATE_ONBOARD_FEATURES * config.max_onboard_observed * n
        + STATE_FUTURE_FEATURES * config.state_future_requests
    )


def state_space(config: ShuttleConfig) -> spaces.Box:
    return spaces.Box(0.0, 1.0, (state_size(config),), np.float32)


def _points_toward(shuttle: Shuttle, cell: tuple[int, int]) -> float:
    # Only the heading's axis is tested, as in the published observation's first two numbers.
    h, x, y = shuttle.heading, shuttle.x, shuttle.y
    tx, ty = cell
    return float((h == 0 and y < ty) or (h == 2 and y > ty) or (h == 1 and x < tx) or (h == 3 and x > tx))


def paper_observation(
    shuttle: Shuttle,
    state: EpisodeState,
    config: ShuttleConfig,
    targets: tuple[Passenger | None, Passenger | None] | None = None,
) -> list[float]:
    """The published 11 floats; "nearest" is by the guidance's cost, not by plain distance.

    ``targets`` may pass in (pickup, drop-off) targets already chosen for this cell and time.
    """
    cell = shuttle.cell
    w, h = config.grid_size
    span = w + h - 2
    if targets is None:
        waiting = state.waiting if len(shuttle.onboard) < config.capacity else ()
        tp = pickup_target(cell, waiting, state.t)
        td = dropoff_target(cell, shuttle.onboard, state.t, config.quirks.dropoff_cost_plus)
    else:
        tp, td = targets
    px, py = tp.origin if tp is not None else cell
    dx, dy = td.destination if td is not None else cell
    x, y = cell
    return [
        _points_toward(shuttle, (px, py)) if tp is not None else 0.0,
        _points_toward(shuttle, (dx, dy)) if td is not None else 0.0,
        (abs(x - px) + abs(y - py)) / span,
        (abs(x - dx) + abs(y - dy)) / span,
        x / w,
        y / h,
        shuttle.heading / 3,
        px / w,
        py / h,
        dx / w,
        dy / h,
    ]


def nearest_drop_offs(shuttle: Shuttle) -> list[Passenger]:
    """The shuttle's onboard passengers, nearest destination first (ties: boarded first)."""
    x, y = shuttle.cell
    return sorted(shuttle.onboard, key=lambda p: abs(p.destination[0] - x) + abs(p.destination[1] - y))


def listed_onboard(shuttle: Shuttle, config: ShuttleConfig) -> list[Passenger]:
    """The onboard passengers the "full" observation lists, in slot order."""
    onboard = nearest_drop_offs(shuttle) if config.observation_frame == "heading" else shuttle.onboard
    return onboard[: config.max_onboard_observed]


def listed_waiting(state: EpisodeState, config: ShuttleConfig) -> tuple[list[Passenger], np.ndarray]:
    """The waiting requests, and for each shuttle the indices of the ones its "full" observation lists
    (its ``max_waiting_observed`` nearest, ties: longest-waiting first), shape (n_shuttles, k)."""
    waiting = [p for p in state.waiting if p.status == WAITING]
    if not waiting:
        return waiting, np.zeros((len(state.shuttles), 0), np.int64)
    pos = np.array([s.cell for s in state.shuttles])
    origins = np.array([p.origin for p in waiting])
    dist = np.abs(origins[None, :, :] - pos[:, None, :]).sum(-1)
    return waiting, np.argsort(dist, axis=1, kind="stable")[:, : config.max_waiting_observed]


class _Frame:
    """How the "full" view writes positions and offsets: in grid axes, or (ahead, right) of each heading."""

    def __init__(self, state: EpisodeState, config: ShuttleConfig) -> None:
        w, h = config.grid_size
        self.heading_frame = config.observation_frame == "heading"
        self.pos = np.array([s.cell for s in state.shuttles], np.float32)
        self.headings = np.array([s.heading for s in state.shuttles])
        self.scale = np.array([w, h], np.float32)
        self.side = float(max(w, h))
        if self.heading_frame:  # rows: each shuttle's ahead and right unit vectors in grid axes
            forward = np.array(FORWARD)
            self.axes = np.stack([forward[self.headings], forward[(self.headings + 1) % 4]], 1).astype(np.float32)

    def offsets(self, deltas: np.ndarray, who=slice(None)) -> np.ndarray:
        """(m, k, 2) grid deltas as the observers ``who`` see them."""
        if self.heading_frame:
            return np.einsum("nkd,nad->nka", deltas, self.axes[who]) / self.side
        return deltas / self.scale


def _own_block(state: EpisodeState, config: ShuttleConfig, frame: _Frame) -> np.ndarray:
    """Grid frame: position, heading one-hot; heading frame: the free cells ahead, right, behind and left,
    then the position. Both end with load and time."""
    w, h = config.grid_size
    n, pos, headings = len(state.shuttles), frame.pos, frame.headings
    block = np.zeros((n, OWN_FEATURES), np.float32)
    if frame.heading_frame:
        room = np.stack([h - 1 - pos[:, 1], w - 1 - pos[:, 0], pos[:, 1], pos[:, 0]], 1)  # N, E, S, W
        turn = (np.arange(4)[None, :] + headings[:, None]) % 4  # ahead, right, behind, left
        block[:, 0:4] = np.take_along_axis(room, turn, 1) / (frame.side - 1)
        block[:, 4:6] = pos / frame.scale
    else:
        block[:, 0:2] = pos / frame.scale
        block[np.arange(n), 2 + headings] = 1.0
    block[:, 6] = [len(s.onboard) / config.capacity for s in state.shuttles]
    block[:, 7] = state.t / config.max_cycles
    return block


def _onboard_block(state: EpisodeState, config: ShuttleConfig, frame: _Frame) -> np.ndarray:
    """Per listed onboard passenger: present, offset to its destination, ride time so far."""
    t, horizon, k_on = state.t, config.max_cycles, config.max_onboard_observed
    block = np.zeros((len(state.shuttles), k_on, ONBOARD_FEATURES), np.float32)
    for i, s in enumerate(state.shuttles):
        onboard = listed_onboard(s, config)
        if not onboard:
            continue
        deltas = np.array([p.destination for p in onboard], np.float32) - frame.pos[i]
        block[i, : len(onboard), 0] = 1.0
        block[i, : len(onboard), 1:3] = frame.offsets(deltas[None], [i])[0]
        block[i, : len(onboard), 3] = [min(1.0, (t - p.pickup_time) / horizon) for p in onboard]
    return block.reshape(len(state.shuttles), -1)


def _waiting_block(
    state: EpisodeState, config: ShuttleConfig, frame: _Frame, listed: tuple[list[Passenger], np.ndarray]
) -> np.ndarray:
    """Per listed waiting request: present, offset to its origin, its trip, wait time so far."""
    n, t, horizon = len(state.shuttles), state.t, config.max_cycles
    block = np.zeros((n, config.max_waiting_observed, WAITING_FEATURES), np.float32)
    waiting, nearest = listed
    if waiting:
        origins = np.array([p.origin for p in waiting], np.float32)
        trips = np.array([p.destination for p in waiting], np.float32) - origins
        waits = np.minimum(1.0, np.array([t - p.request_time for p in waiting], np.float32) / horizon)
        deltas = origins[None, :, :] - frame.pos[:, None, :]  # (n, W, 2)
        k = nearest.shape[1]
        rows = np.arange(n)[:, None]
        block[:, :k, 0] = 1.0
        block[:, :k, 1:3] = frame.offsets(deltas[rows, nearest])
        block[:, :k, 3:5] = frame.offsets(trips[nearest])
        block[:, :k, 5] = waits[nearest]
    return block.reshape(n, -1)


def _other_shuttle_blocks(state: EpisodeState, config: ShuttleConfig, frame: _Frame) -> list[np.ndarray]:
    """The other shuttles, in a fixed order relative to the observer: offset and load; optionally their
    next drop-offs (``other_onboard_observed``) and the stop each last drove to (``other_targets_observed``)."""
    n, pos = len(state.shuttles), frame.pos
    if n == 1:
        return []
    others = (np.arange(n)[:, None] + np.arange(1, n)[None, :]) % n
    loads = np.array([len(s.onboard) / config.capacity for s in state.shuttles], np.float32)
    blocks = [np.concatenate([frame.offsets(pos[others] - pos[:, None, :]), loads[others][..., None]], axis=2)]
    k_other = config.other_onboard_observed
    if k_other:  # where the others are heading: each one's next k drop-offs, nearest to it first
        stops = np.zeros((n, k_other, 2), np.float32)
        present = np.zeros((n, k_other), np.float32)
        for j, s in enumerate(state.shuttles):
            for m, p in enumerate(nearest_drop_offs(s)[:k_other]):
                stops[j, m], present[j, m] = p.destination, 1.0
        rel = stops[others] - pos[:, None, None, :]  # (n, n-1, k, 2)
        rel = frame.offsets(rel.reshape(n, -1, 2)).reshape(n, n - 1, k_other, 2) * present[others][..., None]
        blocks.append(np.concatenate([present[others][..., None], rel], axis=3))
    if config.other_targets_observed:  # the stop each other shuttle's last action named (none before its first)
        present = np.array([s.target is not None for s in state.shuttles], np.float32)
        stops = np.array([s.target or s.cell for s in state.shuttles], np.float32)
        rel = frame.offsets(stops[others] - pos[:, None, :]) * present[others][..., None]
        blocks.append(np.concatenate([present[others][..., None], rel], axis=2))
    return [block.reshape(n, -1) for block in blocks]


def full_observations(
    state: EpisodeState, config: ShuttleConfig, listed: tuple[list[Passenger], np.ndarray] | None = None
) -> np.ndarray:
    """The "full" view of every shuttle at once, shape (n_shuttles, observation_size): its own block, its
    onboard passengers, the nearest waiting requests, then the other shuttles.

    In the "grid" frame offsets are (dx, dy) in grid axes and the shuttle's own block is its
    position and heading. In the "heading" frame every offset is (ahead, right) of the shuttle's
    heading, the frame its actions live in, and the own block starts with the free cells ahead,
    right, behind and left before the grid's edge: "the target is ahead" then reads the same
    whichever way the shuttle faces. The heading frame also lists onboard passengers nearest
    destination first (the grid frame keeps boarding order): one canonical order, so a network need
    not learn that the slots are interchangeable. ``listed``: ``listed_waiting``'s answer, if known.
    """
    frame = _Frame(state, config)
    blocks = [
        _own_block(state, config, frame),
        _onboard_block(state, config, frame),
        _waiting_block(state, config, frame, listed if listed is not None else listed_waiting(state, config)),
        *_other_shuttle_blocks(state, config, frame),
    ]
    return np.concatenate(blocks, axis=1).astype(np.float32, copy=False)


def global_state(state: EpisodeState, config: ShuttleConfig) -> np.ndarray:
    """Everything a centralized critic needs, in absolute coordinates; waiting listed oldest first, then
    (``state_future_requests``) the requests still to come, soonest first."""
    w, h = config.grid_size
    t, horizon = state.t, config.max_cycles
    values = [min(1.0, t / horizon)]
    for s in state.shuttles:
        one_hot = [0.0] * 4
        one_hot[s.heading] = 1.0
        values += [s.x / w, s.y / h, *one_hot, len(s.onboard) / config.capacity]
    waiting = [p for p in state.waiting if p.status == WAITING][: config.max_waiting_observed]
    for p in waiting:
        values += [
            1.0,
            p.origin[0] / w,
            p.origin[1] / h,
            p.destination[0] / w,
            p.destination[1] / h,
            min(1.0, (t - p.request_time) / horizon),
        ]
    values += [0.0] * (STATE_WAITING_FEATURES * (config.max_waiting_observed - len(waiting)))
    k_on = config.max_onboard_observed
    for s in state.shuttles:
        for p in s.onboard[:k_on]:
            values += [1.0, p.destination[0] / w, p.destination[1] / h, min(1.0, (t - p.pickup_time) / horizon)]
        values += [0.0] * (STATE_ONBOARD_FEATURES * (k_on - min(k_on, len(s.onboard))))
    k_future = config.state_future_requests
    future = state.passengers[state.next_release : state.next_release + k_future]
    for p in future:
        values += [
            1.0,
            min(1.0, (p.request_time - t) / horizon),
            p.origin[0] / w,
            p.origin[1] / h,
            p.destination[0] / w,
            p.destination[1] / h,
        ]
    values += [0.0] * (STATE_FUTURE_FEATURES * (k_future - len(future)))
    return np.array(values, np.float32)


HOLD_STOP, HOME_STOP = 0, 1  # the stop actions that drive to the shuttle's own cell and to its start


def stop_targets(
    state: EpisodeState, config: ShuttleConfig, listed: tuple[list[Passenger], np.ndarray] | None = None
) -> list[list[Cell | None]]:
    """For each shuttle, the cell each of its actions drives to in ``action_mode="stop"``.

    Actions: hold (the shuttle's own cell), home (its start cell), then the drop-off of each onboard
    slot and the origin of each waiting slot of its "full" observation, in the observation's order.
    None marks an action with nothing to drive to: an empty slot, or a pickup for a full shuttle. The
    action mask is "not None"; an unmasked None action holds.
    """
    waiting, nearest = listed if listed is not None else listed_waiting(state, config)
    k_on, k_wait = config.max_onboard_observed, config.max_waiting_observed
    out = []
    for shuttle, home in zip(state.shuttles, config.shuttle_starts()):
        drop_offs = [p.destination for p in listed_onboard(shuttle, config)]
        pickups = [waiting[j].origin for j in nearest[shuttle.index]] if len(shuttle.onboard) < config.capacity else []
        out.append(
            [
                shuttle.cell,
                home[0],
                *drop_offs,
                *[None] * (k_on - len(drop_offs)),
                *pickups,
                *[None] * (k_wait - len(pickups)),
            ]
        )
    return out


def action_mask(shuttle: Shuttle, config: ShuttleConfig) -> np.ndarray:
    """1 for each action that moves the shuttle under its guidance (and for `stay`).

    When no heading action moves it: if the cell behind is allowed, the two turns (the first half
    of a U-turn) are marked; if nothing at all is allowed, every action is (they all stay put).
    The mask is never all zeros.
    """
    w, h = config.grid_size
    mask = np.zeros(config.n_actions, np.int8)
    for action in range(3):
        _, (nx, ny) = target_cell(shuttle, action)
        if 0 <= nx < w and 0 <= ny < h and shuttle.guidance.allows(nx, ny):
            mask[action] = 1
    if config.stay_action:
        mask[STAY_ACTION] = 1
    if not mask[:3].any():
        bx, by = FORWARD[(shuttle.heading + 2) % 4]
        behind = (shuttle.x + bx, shuttle.y + by)
        if 0 <= behind[0] < w and 0 <= behind[1] < h and shuttle.guidance.allows(*behind):
            mask[1:3] = 1
        elif not config.stay_action:
            mask[:] = 1
    return mask
