"""The full observation in the heading frame, the stop targets and masks, and ``state()``, for every copy at once.

The same floats as ``masp/envs/shuttle/observation.py`` (``full_observations``, ``stop_targets``,
``global_state``), built with the same float32 and float64 operations so that they are equal bit for bit
(up to the sign of a zero offset). The listed waiting requests are each vehicle's nearest, ties to the
earlier request (the per-object env's stable sort); the listed onboard ones are the nearest drop-offs,
ties to the earlier boarded.
"""

from __future__ import annotations

import numpy as np

from ..shuttle.config import ShuttleConfig
from ..shuttle.observation import OWN_FEATURES, WAITING_FEATURES, observation_size, state_size
from ..shuttle.types import FORWARD
from .motion import HEADINGS
from .state import WAITING, FleetState

_FORWARD = np.array(FORWARD)
_NONE = np.iinfo(np.int64).max  # the sort key of an empty slot


def _waiting_lists(state: FleetState) -> np.ndarray:
    """[B, W] each copy's waiting requests in request order (the per-object env's waiting list), -1 after."""
    waiting = state.status == WAITING
    counts = waiting.sum(1)
    b, p = np.nonzero(waiting)
    column = np.arange(len(b)) - (np.cumsum(counts) - counts)[b]
    lists = np.full((state.copies, counts.max(initial=0)), -1, np.int64)
    lists[b, column] = p
    return lists


def _smallest(keys: np.ndarray, k: int) -> np.ndarray:
    """The ``k`` smallest keys of each row of the last axis, in order (``_NONE`` after the row's own)."""
    if keys.shape[-1] > k:
        keys = np.partition(keys, k - 1, axis=-1)[..., :k]
    elif keys.shape[-1] < k:  # fewer seats than listed slots
        keys = np.concatenate([keys, np.full((*keys.shape[:-1], k - keys.shape[-1]), _NONE)], -1)
    return np.sort(keys, axis=-1)


class Views:
    """One step's listings, derived from the state once and shared by the observation, targets and state()."""

    def __init__(self, state: FleetState, config: ShuttleConfig) -> None:
        w = config.width
        self.copies = np.arange(state.copies)[:, None, None]
        self.cell = state.position // HEADINGS  # [B, N]
        self.heading = state.position % HEADINGS
        self.x, self.y = self.cell % w, self.cell // w
        self.load = (state.seats >= 0).sum(-1)
        ahead, right = _FORWARD[self.heading], _FORWARD[(self.heading + 1) % HEADINGS]  # [B, N, 2]
        self.axes = np.stack([ahead, right], -2)  # [B, N, 2 (ahead, right), 2 (x, y)]
        self.onboard = self._listed_onboard(state, config)
        self.waiting, self.nearest = self._listed_waiting(state, config)

    def _listed_onboard(self, state: FleetState, config: ShuttleConfig) -> np.ndarray:
        """[B, N, k_on] the onboard slots the observation lists: nearest drop-off first, ties to the earlier
        boarded (pickup time, then request order); -1 for none."""
        seats, w = state.seats, config.width
        taken = seats >= 0
        p = np.where(taken, seats, 0)
        destination = state.destination[self.copies, p]
        distance = np.abs(destination % w - self.x[..., None]) + np.abs(destination // w - self.y[..., None])
        boarded = state.pickup_time[self.copies, p] * state.slots + p
        keys = np.where(taken, distance * ((config.max_cycles + 1) * state.slots) + boarded, _NONE)
        keys = _smallest(keys, config.max_onboard_observed)
        return np.where(keys == _NONE, -1, keys % state.slots)

    def _listed_waiting(self, state: FleetState, config: ShuttleConfig) -> tuple[np.ndarray, np.ndarray]:
        """The waiting lists [B, W] and [B, N, min(k, W)] the slots each vehicle lists (nearest origin, ties to
        the earlier request), -1 for none."""
        lists = _waiting_lists(state)
        width = lists.shape[1]
        if width == 0:
            return lists, np.zeros((*self.cell.shape, 0), np.int64)
        w = config.width
        origin = state.origin[self.copies[..., 0], np.maximum(lists, 0)][:, None, :]  # [B, 1, W]
        distance = np.abs(origin % w - self.x[..., None]) + np.abs(origin // w - self.y[..., None])
        keys = np.where(lists[:, None, :] >= 0, distance * width + np.arange(width), _NONE)
        keys = _smallest(keys, min(config.max_waiting_observed, width))
        column = np.where(keys == _NONE, 0, keys % width)
        return lists, np.where(keys == _NONE, -1, lists[self.copies, column])

    def offsets(self, dx: np.ndarray, dy: np.ndarray, side: float) -> np.ndarray:
        """[..., 2] grid deltas at [B, N, ...] as (ahead, right) of each observer's heading, over the side."""
        axes = self.axes.reshape(*self.axes.shape[:2], *(1,) * (dx.ndim - 2), 2, 2)
        ahead = dx * axes[..., 0, 0] + dy * axes[..., 0, 1]
        right = dx * axes[..., 1, 0] + dy * axes[..., 1, 1]
        return np.stack([ahead, right], -1).astype(np.float32) / np.float32(side)


def full_observations(state: FleetState, config: ShuttleConfig, views: Views) -> np.ndarray:
    """[B, N, observation_size] float32: own block, listed onboard, listed waiting, the other vehicles."""
    copies, n = views.cell.shape
    w, h, t, horizon = config.width, config.height, state.t, config.max_cycles
    side = float(max(w, h))
    out = np.zeros((copies, n, observation_size(config)), np.float32)
    x, y = views.x, views.y
    room = np.stack([h - 1 - y, w - 1 - x, y, x], -1)  # free cells north, east, south, west
    turn = (np.arange(HEADINGS) + views.heading[..., None]) % HEADINGS  # ahead, right, behind, left
    out[..., 0:4] = np.take_along_axis(room, turn, -1).astype(np.float32) / np.float32(side - 1)
    out[..., 4] = x.astype(np.float32) / np.float32(w)
    out[..., 5] = y.astype(np.float32) / np.float32(h)
    out[..., 6] = views.load / config.capacity
    out[..., 7] = (t / horizon)[:, None]
    start = OWN_FEATURES

    k_on, cb = config.max_onboard_observed, views.copies
    listed, p = views.onboard >= 0, np.maximum(views.onboard, 0)
    onboard = out[..., start : start + 4 * k_on].reshape(copies, n, k_on, 4)
    destination = state.destination[cb, p]
    offsets = views.offsets(destination % w - x[..., None], destination // w - y[..., None], side)
    ride = np.minimum(1.0, (t[:, None, None] - state.pickup_time[cb, p]) / horizon)
    onboard[..., 0] = listed
    onboard[..., 1:3] = np.where(listed[..., None], offsets, 0.0)
    onboard[..., 3] = np.where(listed, ride, 0.0)
    start += 4 * k_on

    k_wait, k = config.max_waiting_observed, views.nearest.shape[-1]
    listed, p = views.nearest >= 0, np.maximum(views.nearest, 0)
    waiting = out[..., start : start + WAITING_FEATURES * k_wait].reshape(copies, n, k_wait, WAITING_FEATURES)
    origin, destination = state.origin[cb, p], state.destination[cb, p]
    ox, oy = origin % w, origin // w
    waits = np.minimum(1.0, (t[:, None, None] - state.request_time[cb, p]).astype(np.float32) / np.float32(horizon))
    waiting[..., :k, 0] = listed
    waiting[..., :k, 1:3] = np.where(listed[..., None], views.offsets(ox - x[..., None], oy - y[..., None], side), 0)
    trip = views.offsets(destination % w - ox, destination // w - oy, side)
    waiting[..., :k, 3:5] = np.where(listed[..., None], trip, 0.0)
    waiting[..., :k, 5] = np.where(listed, waits, 0.0)
    start += WAITING_FEATURES * k_wait

    if n > 1:  # the others in a fixed order relative to the observer: offset and load
        others = (np.arange(n)[:, None] + np.arange(1, n)[None, :]) % n  # [N, N - 1]
        block = out[..., start:].reshape(copies, n, n - 1, 3)
        block[..., 0:2] = views.offsets(x[:, others] - x[..., None], y[:, others] - y[..., None], side)
        block[..., 2] = (views.load / config.capacity).astype(np.float32)[:, others]
    return out


def stop_targets(state: FleetState, config: ShuttleConfig, views: Views) -> np.ndarray:
    """[B, N, A] the cell each action drives to: hold, home, the listed drop-offs, the listed pickups (none for
    a full vehicle); -1 where there is nothing to drive to."""
    copies, n = views.cell.shape
    k_on, cb = config.max_onboard_observed, views.copies
    targets = np.full((copies, n, config.n_actions), -1, np.int64)
    targets[..., 0] = views.cell
    targets[..., 1] = state.home
    targets[..., 2 : 2 + k_on] = np.where(views.onboard >= 0, state.destination[cb, np.maximum(views.onboard, 0)], -1)
    k = views.nearest.shape[-1]
    pickups = np.where(views.nearest >= 0, state.origin[cb, np.maximum(views.nearest, 0)], -1)
    targets[..., 2 + k_on : 2 + k_on + k] = np.where((views.load < config.capacity)[..., None], pickups, -1)
    return targets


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
    _requests(out[:, start : start + 6 * oldest.shape[1]], state, config, oldest, t - state.request_time)
    start += 6 * k_wait

    k_on = config.max_onboard_observed
    onboard = out[:, start : start + 4 * k_on * n].reshape(copies, n, k_on, 4)
    seats, cb = state.seats, views.copies
    taken, p = seats >= 0, np.maximum(seats, 0)
    boarded = _smallest(np.where(taken, state.pickup_time[cb, p] * state.slots + p, _NONE), k_on)
    listed, p = boarded != _NONE, np.where(boarded == _NONE, 0, boarded % state.slots)
    destination = state.destination[cb, p]
    onboard[..., 0] = listed
    onboard[..., 1] = np.where(listed, destination % w / w, 0.0)
    onboard[..., 2] = np.where(listed, destination // w / h, 0.0)
    onboard[..., 3] = np.where(listed, np.minimum(1.0, (t[..., None] - state.pickup_time[cb, p]) / horizon), 0.0)
    start += 4 * k_on * n

    k_future = config.state_future_requests
    if k_future:  # the requests still to come, soonest first: the slots after the last made
        made = (state.status >= WAITING).sum(1, keepdims=True)
        future = made + np.arange(k_future)
        future = np.where(future < state.n_requests[:, None], future, -1)
        _future(out[:, start:], state, config, future)
    return out.astype(np.float32)


def _requests(out: np.ndarray, state: FleetState, config: ShuttleConfig, slots: np.ndarray, waited) -> None:
    """Waiting requests as state() lists them: present, origin, destination, wait so far."""
    w, h = config.width, config.height
    copies = np.arange(state.copies)[:, None]
    block = out.reshape(state.copies, slots.shape[1], 6)
    listed, p = slots >= 0, np.maximum(slots, 0)
    origin, destination = state.origin[copies, p], state.destination[copies, p]
    wait = np.minimum(1.0, waited[copies, p] / config.max_cycles)
    for column, value in enumerate((1.0, origin % w / w, origin // w / h, destination % w / w, destination // w / h)):
        block[..., column] = np.where(listed, value, 0.0)
    block[..., 5] = np.where(listed, wait, 0.0)


def _future(out: np.ndarray, state: FleetState, config: ShuttleConfig, slots: np.ndarray) -> None:
    """Requests not yet made, as state() lists them: present, steps until made, origin, destination."""
    w, h = config.width, config.height
    copies = np.arange(state.copies)[:, None]
    block = out.reshape(state.copies, slots.shape[1], 6)
    listed, p = slots >= 0, np.maximum(slots, 0)
    origin, destination = state.origin[copies, p], state.destination[copies, p]
    until = np.minimum(1.0, (state.request_time[copies, p] - state.t[:, None]) / config.max_cycles)
    values = (1.0, until, origin % w / w, origin // w / h, destination % w / w, destination // w / h)
    for column, value in enumerate(values):
        block[..., column] = np.where(listed, value, 0.0)
