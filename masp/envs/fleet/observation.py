"""The full observation in the heading frame, the stop targets and masks, and ``state()``, for every copy at once.

The same floats as ``masp/envs/shuttle/observation.py`` (``full_observations``, ``stop_targets``,
``global_state``), built with the same float32 and float64 operations so that they are equal bit for bit
(up to the sign of a zero offset). The listed waiting requests are each vehicle's nearest, ties to the
earlier request (the per-object env's stable sort); the listed onboard ones are the nearest drop-offs,
ties to the earlier boarded.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..shuttle.config import ShuttleConfig
from ..shuttle.observation import (
    ONBOARD_FEATURES,
    OTHER_FEATURES,
    OWN_FEATURES,
    WAITING_FEATURES,
    observation_size,
    state_size,
)
from ..shuttle.types import FORWARD
from .motion import HEADINGS
from .state import FleetState

_FORWARD = np.array(FORWARD)
_NONE = np.iinfo(np.int64).max  # the sort key of an empty slot


def _waiting_lists(state: FleetState) -> np.ndarray:
    """[B, W] each copy's waiting requests in request order (the per-object env's waiting list), -1 after;
    as wide as the longest list, at least one column, so that every gather has something to read."""
    return state.waiting[:, : max(1, state.n_waiting.max(initial=0))]


def _smallest(keys: np.ndarray, k: int, empty: int = _NONE) -> np.ndarray:
    """The ``k`` smallest keys of each row of the last axis, in order (``empty`` after the row's own)."""
    if keys.shape[-1] > 256:  # a long row: select, then sort the few (numpy's SIMD sort is faster up to ~200)
        keys = np.partition(keys, k - 1, axis=-1)[..., :k]
    elif keys.shape[-1] < k:  # fewer than listed slots
        keys = np.concatenate([keys, np.full((*keys.shape[:-1], k - keys.shape[-1]), empty, keys.dtype)], -1)
    return np.sort(keys, axis=-1)[..., :k]


@dataclass(frozen=True)
class _Relative:
    """Lookups of a cell seen by an observer (a cell and a heading) at ``index = base[position] + key[cell]``:
    ``offset`` the (ahead, right) offset over the grid's longer side in float32, as the per-object env computes
    it, and ``distance`` the Manhattan distance shifted left by ``SHIFT``. ``offset``'s row ``ZERO`` is (0, 0),
    for a slot with nothing listed."""

    base: np.ndarray  # [positions] the observer's part of an index: heading, then (width - 1 - x, height - 1 - y)
    key: np.ndarray  # [cells] a cell's part: (x, y)
    centre: int  # the index of a zero offset seen heading north: a trip's key difference is added to it
    per_heading: int  # indices per heading
    offset: np.ndarray  # [indices + 1] (ahead, right) float32 pairs, viewed as one int64 each (one gather)
    distance: np.ndarray  # [indices] int32, Manhattan distance << SHIFT
    own: np.ndarray  # [positions, 3] the float32 pairs of free cells (ahead, right), (behind, left) over
    # (side - 1) and (x / w, y / h), each viewed as one int64


SHIFT = 16  # room for a waiting-list column below a distance in one int32 sort key
_LAST = np.int32(2**30)  # a sort key above every real one: an empty column


@functools.cache
def _relative(width: int, height: int) -> _Relative:
    span_x, span_y = 2 * width - 1, 2 * height - 1
    heading, dx, dy = (a.ravel() for a in np.indices((HEADINGS, span_x, span_y)))
    dx, dy = dx - (width - 1), dy - (height - 1)
    ahead, right = _FORWARD[heading], _FORWARD[(heading + 1) % HEADINGS]
    side = np.float32(max(width, height))
    offset = np.stack([dx * ahead[:, 0] + dy * ahead[:, 1], dx * right[:, 0] + dy * right[:, 1]], -1)
    offset = offset.astype(np.float32) / side
    distance = ((np.abs(dx) + np.abs(dy)) << SHIFT).astype(np.int32)
    position = np.arange(width * height * HEADINGS)
    cell, h = position // HEADINGS, position % HEADINGS
    x, y = cell % width, cell // width
    base = h * span_x * span_y + (width - 1 - x) * span_y + (height - 1 - y)
    cells = np.arange(width * height)
    key = (cells % width) * span_y + cells // width
    room = np.stack([height - 1 - y, width - 1 - x, y, x], -1)  # free cells north, east, south, west
    turn = (np.arange(HEADINGS) + h[:, None]) % HEADINGS  # ahead, right, behind, left
    own = np.concatenate(
        [
            np.take_along_axis(room, turn, -1).astype(np.float32) / (side - np.float32(1)),
            (x.astype(np.float32) / np.float32(width))[:, None],
            (y.astype(np.float32) / np.float32(height))[:, None],
        ],
        -1,
    )
    pairs = np.concatenate([offset, np.zeros((1, 2), np.float32)]).view(np.int64).ravel()
    own = np.ascontiguousarray(own).view(np.int64)
    return _Relative(base, key, (width - 1) * span_y + height - 1, span_x * span_y, pairs, distance, own)


def _flat(rows: np.ndarray, columns: np.ndarray, width: int) -> np.ndarray:
    """Indices into a raveled [B, width] array of (row, column) pairs: np.take is many times faster than
    multi-axis fancy indexing."""
    return rows * width + columns


class Views:
    """One step's listings, derived from the state once and shared by the observation, targets and state()."""

    def __init__(self, state: FleetState, config: ShuttleConfig) -> None:
        w = config.width
        self.relative = relative = _relative(config.width, config.height)
        self.copies = np.arange(state.copies)[:, None, None]
        self.position = state.position
        self.cell = state.position // HEADINGS  # [B, N]
        self.heading = state.position % HEADINGS
        self.x, self.y = self.cell % w, self.cell // w
        self.base = relative.base.take(state.position)  # [B, N] each vehicle as an observer
        self.load = (state.seats >= 0).sum(-1)
        self.onboard = self._listed_onboard(state, config)
        self.waiting = _waiting_lists(state)  # [B, W] requests
        self.nearest = self._listed_waiting(state, config)  # [B, N, k_wait] columns of ``waiting``, -1 for none

    def _listed_onboard(self, state: FleetState, config: ShuttleConfig) -> np.ndarray:
        """[B, N, k_on] the onboard requests the observation lists: nearest drop-off first, ties to the earlier
        boarded (pickup time, then request order); -1 for none."""
        seats, columns = state.seats, state.request_columns
        taken = seats >= 0
        flat = _flat(self.copies, np.where(taken, seats, 0), columns)
        destination = state.destination.take(flat)
        distance = self.relative.distance.take(self.base[..., None] + self.relative.key.take(destination))
        boarded = state.pickup_time.take(flat) * columns + seats
        keys = np.where(taken, (distance >> SHIFT) * ((config.max_cycles + 1) * columns) + boarded, _NONE)
        keys = _smallest(keys, config.max_onboard_observed)
        return np.where(keys == _NONE, -1, keys % columns)

    def _listed_waiting(self, state: FleetState, config: ShuttleConfig) -> np.ndarray:
        """[B, N, k_wait] the columns of the waiting lists each vehicle lists (nearest origin, ties to the
        earlier request), -1 for none."""
        width, k = self.waiting.shape[1], config.max_waiting_observed
        listed = self.waiting >= 0
        origin = state.origin.take(_flat(self.copies[..., 0], np.maximum(self.waiting, 0), state.request_columns))
        order = np.where(listed, np.arange(width, dtype=np.int32), _LAST)  # [B, W]: ties to the earlier request
        where = self.base[..., None] + self.relative.key.take(origin)[:, None, :]
        keys = _smallest(self.relative.distance.take(where) + order[:, None], k, _LAST)
        return np.where(keys >= _LAST, -1, keys & ((1 << SHIFT) - 1))

    def seen(self, cells: np.ndarray, listed: np.ndarray) -> np.ndarray:
        """[B, N, ...] ``cells`` (at [B, N, ...]) as each observer sees them: (ahead, right) over the side as a
        float32 pair in one int64; (0, 0) where not ``listed``."""
        base = self.base.reshape(*self.base.shape, *(1,) * (cells.ndim - 2))
        index = np.where(listed, base + self.relative.key.take(cells), len(self.relative.offset) - 1)
        return self.relative.offset.take(index)


def _pairs(out: np.ndarray, start: int, count: int, step: int) -> np.ndarray:
    """[B, N, count] an int64 view of the float32 pairs ``out[..., start + step * j : start + step * j + 2]``:
    a pair written as one 8-byte item is several times faster than two strided floats."""
    copies, n, size = out.shape
    return np.ndarray((copies, n, count), np.int64, out, 4 * start, (4 * n * size, 4 * size, 4 * step))


def _every(out: np.ndarray, start: int, count: int, step: int) -> np.ndarray:
    """[B, N, count] the view ``out[..., start + step * j]``."""
    return out[..., start : start + step * count : step]


def full_observations(state: FleetState, config: ShuttleConfig, views: Views) -> np.ndarray:
    """[B, N, observation_size] float32: own block, listed onboard, listed waiting, the other vehicles, each
    written into its place (every entry is written)."""
    copies, n = views.cell.shape
    t, horizon = state.t, config.max_cycles
    out = np.empty((copies, n, observation_size(config)), np.float32)
    _pairs(out, 0, 3, 2)[...] = views.relative.own.take(views.position, axis=0)
    out[..., 6] = views.load / config.capacity
    out[..., 7] = (t / horizon)[:, None]
    start = OWN_FEATURES

    k_on = config.max_onboard_observed
    listed = views.onboard >= 0
    flat = _flat(views.copies, np.maximum(views.onboard, 0), state.request_columns)
    ride = np.minimum(1.0, (t[:, None, None] - state.pickup_time.take(flat)) / horizon)
    _every(out, start, k_on, ONBOARD_FEATURES)[...] = listed
    _pairs(out, start + 1, k_on, ONBOARD_FEATURES)[...] = views.seen(state.destination.take(flat), listed)
    _every(out, start + 3, k_on, ONBOARD_FEATURES)[...] = np.where(listed, ride, 0.0)
    start += ONBOARD_FEATURES * k_on

    _waiting_block(out, start, state, config, views)
    start += WAITING_FEATURES * config.max_waiting_observed

    if n > 1:  # the others in a fixed order relative to the observer: offset and load
        others = (np.arange(n)[:, None] + np.arange(1, n)[None, :]) % n  # [N, N - 1]
        seen = views.base[..., None] + np.take(views.relative.key.take(views.cell), others, axis=1)
        _pairs(out, start, n - 1, OTHER_FEATURES)[...] = views.relative.offset.take(seen)
        loads = (views.load / config.capacity).astype(np.float32)
        _every(out, start + 2, n - 1, OTHER_FEATURES)[...] = loads.take(others, axis=1)
    return out


def _waiting_block(out: np.ndarray, start: int, state: FleetState, config: ShuttleConfig, views: Views) -> None:
    """Per listed waiting request: present, its origin as seen, its trip as seen, its wait so far."""
    relative, width, k = views.relative, views.waiting.shape[1], config.max_waiting_observed
    slots = _flat(views.copies[..., 0], np.maximum(views.waiting, 0), state.request_columns)  # [B, W]
    origin, destination = state.origin.take(slots), state.destination.take(slots)
    trip = relative.key.take(destination) - relative.key.take(origin) + relative.centre  # [B, W]
    wait = (state.t[:, None] - state.request_time.take(slots)).astype(np.float32) / np.float32(config.max_cycles)
    wait = np.minimum(np.float32(1.0), wait)
    listed = views.nearest >= 0
    column = _flat(views.copies, np.maximum(views.nearest, 0), width)  # [B, N, k]
    heading_base = (views.heading * relative.per_heading)[..., None]
    trip_index = np.where(listed, heading_base + trip.take(column), len(relative.offset) - 1)
    _every(out, start, k, WAITING_FEATURES)[...] = listed
    _pairs(out, start + 1, k, WAITING_FEATURES)[...] = views.seen(origin.take(column), listed)
    _pairs(out, start + 3, k, WAITING_FEATURES)[...] = relative.offset.take(trip_index)
    _every(out, start + 5, k, WAITING_FEATURES)[...] = np.where(listed, wait.take(column), np.float32(0))


def stop_targets(state: FleetState, config: ShuttleConfig, views: Views) -> np.ndarray:
    """[B, N, A] the cell each action drives to: hold, home, the listed drop-offs, the listed pickups (none for
    a full vehicle); -1 where there is nothing to drive to."""
    copies, n = views.cell.shape
    drop_offs = state.destination.take(_flat(views.copies, np.maximum(views.onboard, 0), state.request_columns))
    slots = views.waiting.take(_flat(views.copies, np.maximum(views.nearest, 0), views.waiting.shape[1]))
    pickups = state.origin.take(_flat(views.copies, np.maximum(slots, 0), state.request_columns))
    room = (views.load < config.capacity)[..., None]
    return np.concatenate(
        [
            views.cell[..., None],
            np.broadcast_to(state.home, (copies, n))[..., None],
            np.where(views.onboard >= 0, drop_offs, -1),
            np.where((views.nearest >= 0) & room, pickups, -1),
        ],
        -1,
    )


def global_state(state: FleetState, config: ShuttleConfig, views: Views) -> np.ndarray:
    """[B, state_size] float32, the per-object env's ``state()`` of every copy."""
    w, h, horizon = config.width, config.height, config.max_cycles
    copies, n = views.cell.shape
    t = state.t[:, None]
    out = np.zeros((copies, state_size(config)), np.float64)
    out[:, 0] = np.minimum(1.0, state.t / horizon)
    vehicles = out[:, 1 : 1 + 7 * n].reshape(copies, n, 7)
    vehicles[..., 0], vehicles[..., 1] = views.x / w, views.y / h
    np.put_along_axis(vehicles[..., 2:6], views.heading[..., None], 1.0, -1)
    vehicles[..., 6] = views.load / config.capacity
    start = 1 + 7 * n

    k_wait = config.max_waiting_observed
    oldest = views.waiting[:, :k_wait]
    _requests(out[:, start : start + 6 * oldest.shape[1]], state, config, oldest, to_come=False)
    start += 6 * k_wait

    k_on = config.max_onboard_observed
    onboard = out[:, start : start + 4 * k_on * n].reshape(copies, n, k_on, 4)
    seats, cb = state.seats, views.copies
    taken, p = seats >= 0, np.maximum(seats, 0)
    boarded = _smallest(np.where(taken, state.pickup_time[cb, p] * state.request_columns + p, _NONE), k_on)
    listed, p = boarded != _NONE, np.where(boarded == _NONE, 0, boarded % state.request_columns)
    destination = state.destination[cb, p]
    onboard[..., 0] = listed
    onboard[..., 1] = np.where(listed, destination % w / w, 0.0)
    onboard[..., 2] = np.where(listed, destination // w / h, 0.0)
    onboard[..., 3] = np.where(listed, np.minimum(1.0, (t[..., None] - state.pickup_time[cb, p]) / horizon), 0.0)
    start += 4 * k_on * n

    k_future = config.state_future_requests
    if k_future:  # the requests still to come, soonest first: the columns after the last made
        future = state.released[:, None] + np.arange(k_future)
        future = np.where(future < state.n_requests[:, None], future, -1)
        _requests(out[:, start:], state, config, future, to_come=True)
    return out.astype(np.float32)


def _requests(out: np.ndarray, state: FleetState, config: ShuttleConfig, slots: np.ndarray, to_come: bool) -> None:
    """Requests as state() lists them, 6 columns each: waiting ones as present, origin, destination, wait so
    far; ones still to come (``to_come``) as present, steps until made, origin, destination."""
    w, h = config.width, config.height
    copies = np.arange(state.copies)[:, None]
    block = out.reshape(state.copies, slots.shape[1], 6)
    listed, p = slots >= 0, np.maximum(slots, 0)
    origin, destination = state.origin[copies, p], state.destination[copies, p]
    cells = (origin % w / w, origin // w / h, destination % w / w, destination // w / h)
    since_made = (state.t[:, None] - state.request_time[copies, p]) / config.max_cycles
    values = (1.0, np.minimum(1.0, -since_made), *cells) if to_come else (1.0, *cells, np.minimum(1.0, since_made))
    for column, value in enumerate(values):
        block[..., column] = np.where(listed, value, 0.0)
