"""What a vehicle sees on a road network, its stop targets and masks, and ``state()``, for every copy at once.

Its own layout (docs/fleet-core.md, "On a road network"), every entry in [-1, 1]: coordinates in the
network's bounding box mapped to [-1, 1], offsets as differences of coordinates over the box's sides, travel
times and ETAs over the network's longest shortest travel time, clocks over ``max_cycles`` (both capped at 1).
An ETA is in steps under the motion rule (``network_motion.eta``). The listed waiting requests are each
vehicle's soonest reached origins, ties to the earlier request; the listed onboard ones the soonest reached
drop-offs, ties to the earlier boarded (pickup time, then request), as the grid's by distance.

=========================  ===================================================================================
block (size)               features
=========================  ===================================================================================
own (7)                    x, y, steps left on the edge, at a node (0/1), load / capacity, time, ETA home
each listed onboard (5)    present, offset to its destination (2), ETA there, ride time so far
each listed waiting (8)    present, offset to its origin (2), ETA there, trip offset (2), trip travel time, wait
the other vehicles (4)     offset to each (x of each, then y of each), ETA to the node each is at or reaching,
                           load / capacity of each: four planes of N - 1, the next vehicle first in each
the nearest others (4)     with ``others_observed = k``, in place of the block above: the same four planes of
                           k, for the k other vehicles soonest reached (ETA to the node each is at or
                           reaching, ties to the lower vehicle index), the nearest first (k <= N - 1: every
                           slot holds a vehicle, so no present flag)
=========================  ===================================================================================

``state()``: time; per vehicle x, y, steps left, at a node, load; the oldest ``max_waiting_observed`` waiting
requests (present, origin x, y, destination x, y, wait); per vehicle its first ``max_onboard_observed`` riders
by boarding order (present, destination x, y, ride time); the ``state_future_requests`` requests to come
(present, steps until made, origin x, y, destination x, y).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from masp.core import validation

from ..shuttle.config import ShuttleConfig
from . import network_motion
from .network_motion import NetworkMotion
from .observation import _NONE, _flat, _smallest, _waiting_lists
from .state import FleetState

ROWS_BYTES = 64 * 1024**2  # the most a copy's rows of the travel times may take (NetworkViews.travel_to)
# One copy ranks its listings from the items at each vehicle's nearest nodes (_nearest_items) from this many
# keys (vehicles x items) on: below it, ranking every key costs less than the candidates' bookkeeping.
NEAR_FIRST_KEYS = 1 << 16
OWN_FEATURES, ONBOARD_FEATURES, WAITING_FEATURES, OTHER_FEATURES = 7, 5, 8, 4
STATE_VEHICLE_FEATURES, STATE_WAITING_FEATURES, STATE_ONBOARD_FEATURES, STATE_FUTURE_FEATURES = 5, 6, 4, 6


def check_others_observed(config: ShuttleConfig, others_observed: int | None) -> None:
    """``others_observed``: None (all N - 1 others) or a count of nearest others in [1, N - 1]."""
    if others_observed is not None and config.n_shuttles < 2:
        validation.fail("others_observed", "None with a single vehicle (there are no others)", others_observed)
    validation.integer("others_observed", others_observed, 1, config.n_shuttles - 1, optional=True)


def others_slots(config: ShuttleConfig, others_observed: int | None = None) -> int:
    """The slots of the other-vehicles block: ``others_observed``, or all N - 1 others with None."""
    return config.n_shuttles - 1 if others_observed is None else others_observed


def observation_size(config: ShuttleConfig, others_observed: int | None = None) -> int:
    return (
        OWN_FEATURES
        + ONBOARD_FEATURES * config.max_onboard_observed
        + WAITING_FEATURES * config.max_waiting_observed
        + OTHER_FEATURES * others_slots(config, others_observed)
    )


def state_size(config: ShuttleConfig) -> int:
    n = config.n_shuttles
    return (
        1
        + STATE_VEHICLE_FEATURES * n
        + STATE_WAITING_FEATURES * config.max_waiting_observed
        + STATE_ONBOARD_FEATURES * config.max_onboard_observed * n
        + STATE_FUTURE_FEATURES * config.state_future_requests
    )


def observation_space(config: ShuttleConfig, others_observed: int | None = None) -> spaces.Dict:
    box = spaces.Box(-1.0, 1.0, (observation_size(config, others_observed),), np.float32)
    return spaces.Dict({"observation": box, "action_mask": spaces.Box(0, 1, (config.n_actions,), np.int8)})


def state_space(config: ShuttleConfig) -> spaces.Box:
    return spaces.Box(-1.0, 1.0, (state_size(config),), np.float32)


class NetworkViews:
    """One step's positions and listings on a network, derived once and shared by the observation, the
    targets and state()."""

    def __init__(self, state: FleetState, config: ShuttleConfig, motion: NetworkMotion) -> None:
        self.motion = motion
        self.copies = np.arange(state.copies)[:, None, None]
        position = state.position
        self.node = motion.node_at.take(position)  # [B, N], -1 inside an edge
        self.reaches = motion.reaches.take(position)
        self.steps_left = motion.steps_left.take(position)
        self.x, self.y = np.take(motion.scaled[0], position), np.take(motion.scaled[1], position)  # in [0, 1]
        self.load = (state.seats >= 0).sum(-1)
        v = motion.num_nodes
        self._rows = None  # one copy: the table's rows of the nodes its vehicles reach, [N, V], made when read
        self._by_rows = state.copies == 1 and self.reaches.size * v * motion.travel.itemsize <= ROWS_BYTES
        self.waiting = _waiting_lists(state)  # [B, W] requests
        self.onboard = self._listed_onboard(state, config)  # [B, N, k_on] requests, -1 for none
        self.nearest = self._listed_waiting(state, config)  # [B, N, k_wait] columns of ``waiting``, -1 for none

    def eta(self, nodes: np.ndarray) -> np.ndarray:
        """[B, N, ...] steps from each vehicle to ``nodes`` ([B, N, ...] or [B, 1, ...])."""
        extra = (1,) * (nodes.ndim - 2)
        reaches = self.reaches.reshape(*self.reaches.shape, *extra)
        steps = self.steps_left.reshape(*self.steps_left.shape, *extra)
        return steps + self.motion.travel.take(reaches * self.motion.num_nodes + nodes)

    def travel_to(self, nodes: np.ndarray) -> np.ndarray:
        """[B, N, M] the travel times from the node each vehicle reaches to each of its copy's ``nodes`` [B, M]
        (steps left not added). With one copy, a gather along each vehicle's row of the table (a row of V
        fits in the cache), about twice as fast as a gather of random pairs."""
        if self._by_rows:
            if self._rows is None:
                v = self.motion.num_nodes
                self._rows = np.take(self.motion.travel.reshape(v, v), self.reaches[0], axis=0)
            return self._rows.take(nodes[0], axis=1)[None]
        return self.motion.travel.take(self.reaches[..., None] * self.motion.num_nodes + nodes[:, None, :])

    def offset(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """[B, N, ...] twice: the x and y offsets from each vehicle to ``nodes`` ([B, N, ...]) over the box's
        sides, in float32, one array per axis (interleaved pairs would be strided writes several times slower)."""
        extra = (1,) * (nodes.ndim - 2)
        x, y = self.x.reshape(*self.x.shape, *extra), self.y.reshape(*self.y.shape, *extra)
        return np.take(self.motion.scaled[0], nodes) - x, np.take(self.motion.scaled[1], nodes) - y

    def _listed_onboard(self, state: FleetState, config: ShuttleConfig) -> np.ndarray:
        seats, columns, capacity = state.seats, state.request_columns, config.capacity
        taken = seats >= 0
        flat = _flat(self.copies, np.where(taken, seats, 0), columns)
        boarded = np.where(taken, state.pickup_time.take(flat) * columns + seats, _NONE)
        order = np.argsort(boarded, axis=-1, kind="stable")  # seats in boarding order, free ones last
        rank = np.argsort(order, axis=-1)
        eta = self.eta(state.destination.take(flat))
        keys = _smallest(np.where(taken, eta * capacity + rank, _NONE), config.max_onboard_observed)
        seat = np.take_along_axis(order, np.where(keys == _NONE, 0, keys % capacity), -1)
        return np.where(keys == _NONE, -1, np.take_along_axis(seats, seat, -1))

    def _listed_waiting(self, state: FleetState, config: ShuttleConfig) -> np.ndarray:
        """The soonest reached origins, ties to the earlier request: the smallest keys ``travel * W + column``
        (the vehicle's steps left on its edge are in every ETA it ranks, so they change no order), in int32
        where every key fits (half the bytes of int64 to write and partition: this is the listing of every
        vehicle's view of every waiting request, N x W keys)."""
        width = self.waiting.shape[1]
        listed = self.waiting >= 0
        origin = state.origin.take(_flat(self.copies[..., 0], np.maximum(self.waiting, 0), state.request_columns))
        if state.copies == 1 and listed.all() and self.reaches.size * width >= NEAR_FIRST_KEYS:
            keys = _nearest_items(self.motion, self.reaches[0], origin[0], config.max_waiting_observed, False)
            return np.where(keys == _NONE, -1, keys % width)[None]
        fits = (self.motion.longest_eta + 1) * width < np.iinfo(np.int32).max
        dtype, none = (np.int32, np.iinfo(np.int32).max) if fits else (np.int64, _NONE)
        keys = np.multiply(self.travel_to(origin), dtype(width), dtype=dtype)
        keys += np.arange(width, dtype=dtype)
        if not listed.all():
            keys = np.where(listed[:, None, :], keys, none)
        keys = _smallest(keys, config.max_waiting_observed, none)
        return np.where(keys == none, -1, keys % width)

    def listed_requests(self, state: FleetState) -> tuple[np.ndarray, np.ndarray]:
        """The listed waiting requests [B, N, k_wait] (-1 for none) and their present flags."""
        listed = self.nearest >= 0
        column = _flat(self.copies, np.maximum(self.nearest, 0), self.waiting.shape[1])
        return np.where(listed, self.waiting.take(column), -1), listed


def _nearest_items(motion: NetworkMotion, at: np.ndarray, items: np.ndarray, k: int, mine: bool) -> np.ndarray:
    """[N, k] the smallest keys ``travel * M + item`` of each observer at the nodes ``at`` [N] over the items
    at the nodes ``items`` [M] (``mine``: item ``i`` is observer ``i``'s own, left out), ``_NONE`` after the
    last: the full ranking's keys exactly, from the items at each observer's ``NEAREST_NODES`` nearest nodes
    (a few thousand candidates, not N x M keys). Those hold every item as near as the k-th but where nodes
    as near lie beyond them: those rows fall back to the full ranking."""
    nodes, times, beyond = motion.nearest_nodes(network_motion.NEAREST_NODES)
    count = np.bincount(items, minlength=motion.num_nodes).astype(np.int32)
    near, near_times = nodes.take(at, axis=0), times.take(at, axis=0)  # [N, C], nearest first
    near_count = count.take(near)
    held = np.cumsum(near_count, axis=1, dtype=np.int32)  # items up to each near node, the observer's own too
    reached = held[:, -1] >= k + mine
    threshold = np.take_along_axis(near_times, np.argmax(held >= k + mine, axis=1)[:, None], 1)[:, 0]
    threshold = np.where(reached, threshold, np.iinfo(np.int32).max)  # too few near: all the near nodes' items
    outside = beyond.take(at)
    exact = (threshold < outside) | (outside == np.iinfo(np.int32).max)  # no node as near lies beyond
    threshold = np.where(exact, threshold, -1)  # (the others: none here, ranked in full below)
    within = near_times <= threshold[:, None]
    width = int(within.sum(1).max(initial=1))
    row, column = np.divmod(np.flatnonzero(within[:, :width] & (near_count[:, :width] > 0)), width)
    node, span = near[row, column], (motion.longest_eta + 1) * len(items)
    item, pair = _items_at(items, count, node)
    observer = row[pair]
    keys = observer * span + near_times[row, column][pair].astype(np.int64) * len(items) + item
    if mine:
        keys = keys[item != observer]
    keys.sort()
    listed = np.bincount(keys // span, minlength=len(at))
    slot = (np.cumsum(listed) - listed)[:, None] + np.arange(k)
    present = np.arange(k) < listed[:, None]
    out = np.full((len(at), k), _NONE, np.int64)
    out[present] = keys[slot[present]] - np.repeat(np.arange(len(at)) * span, np.minimum(listed, k))
    missed = np.flatnonzero(~exact)
    if len(missed):
        full = motion.travel.take(at[missed, None] * motion.num_nodes + items).astype(np.int64) * len(items)
        full += np.arange(len(items))
        if mine:
            full[np.arange(len(missed)), missed] = _NONE
        out[missed] = _smallest(full, k)
    return out


def _items_at(items: np.ndarray, count: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every item at each of ``nodes`` (the items at node ``nodes[0]`` first, in item order, then at
    ``nodes[1]``...), and for each the place in ``nodes`` it came from."""
    grouped = np.argsort(items, kind="stable")  # the items node by node, in item order
    first = np.cumsum(count) - count  # each node's first place in ``grouped``
    per_node = count.take(nodes)
    pair = np.repeat(np.arange(len(nodes)), per_node)
    rank = np.arange(len(pair)) - np.repeat(np.cumsum(per_node) - per_node, per_node)
    return grouped.take(first.take(nodes)[pair] + rank), pair


def _capped(values: np.ndarray, scale: float) -> np.ndarray:
    return np.minimum(np.float32(1), values * np.float32(1 / scale))


def _blocks(out: np.ndarray, start: int, count: int, size: int) -> np.ndarray:
    """[B, N, count, size] the view of ``count`` blocks of ``size`` features from ``start``."""
    return out[..., start : start + count * size].reshape(*out.shape[:2], count, size)


def _write(block: np.ndarray, listed: np.ndarray, *features: np.ndarray) -> None:
    """Feature ``f`` of every slot of ``block`` [B, N, k, F]: ``listed`` (0/1) first, then ``features[f - 1]``
    where listed, 0 elsewhere."""
    block[..., 0] = listed
    for column, values in enumerate(features, 1):
        np.multiply(values, listed, out=block[..., column], casting="unsafe")


def observations(
    state: FleetState, config: ShuttleConfig, views: NetworkViews, others_observed: int | None = None
) -> np.ndarray:
    """[B, N, observation_size] float32 (the layout in the module's docstring); ``others_observed``: the
    nearest others listed, or None for all N - 1."""
    motion, scale, horizon = views.motion, views.motion.time_scale, config.max_cycles
    copies, n = views.node.shape
    out = np.empty((copies, n, observation_size(config, others_observed)), np.float32)  # every entry written
    out[..., 0] = np.take(motion.placed[0], state.position)
    out[..., 1] = np.take(motion.placed[1], state.position)
    out[..., 2] = _capped(views.steps_left, scale)
    out[..., 3] = views.node >= 0
    out[..., 4] = views.load / config.capacity
    out[..., 5] = _capped(state.t, horizon)[:, None]
    out[..., 6] = _capped(views.eta(np.broadcast_to(state.home, (copies, n))), scale)
    start = OWN_FEATURES

    k_on, columns = config.max_onboard_observed, state.request_columns
    listed = views.onboard >= 0
    flat = _flat(views.copies, np.maximum(views.onboard, 0), columns)
    destination = state.destination.take(flat)
    ride = _capped(state.t[:, None, None] - state.pickup_time.take(flat), horizon)
    block = _blocks(out, start, k_on, ONBOARD_FEATURES)
    _write(block, listed, *views.offset(destination), _capped(views.eta(destination), scale), ride)
    start += ONBOARD_FEATURES * k_on

    k_wait = config.max_waiting_observed
    request, listed = views.listed_requests(state)
    flat = _flat(views.copies, np.maximum(request, 0), columns)
    origin, destination = state.origin.take(flat), state.destination.take(flat)
    trip = motion.travel.take(origin * motion.num_nodes + destination)
    trip_x, trip_y = (axis.take(destination) - axis.take(origin) for axis in motion.scaled)
    wait = _capped(state.t[:, None, None] - state.request_time.take(flat), horizon)
    eta = _capped(views.eta(origin), scale)
    block = _blocks(out, start, k_wait, WAITING_FEATURES)
    _write(block, listed, *views.offset(origin), eta, trip_x, trip_y, _capped(trip, scale), wait)
    start += WAITING_FEATURES * k_wait

    if others_observed is not None:
        _nearest_block(_blocks(out, start, OTHER_FEATURES, others_observed), config, views)
    elif n > 1:
        _others_block(_blocks(out, start, OTHER_FEATURES, n - 1), config, views)
    return out


def _rolled(values: np.ndarray) -> np.ndarray:
    """[B, N, N - 1] a read-only view whose row ``i`` is ``values[:, i + 1], ..., values[:, i - 1]``: the
    others in a fixed order relative to each observer, the next vehicle first. A strided view of the values
    laid twice end to end, so that no gather is made."""
    copies, n = values.shape
    doubled = np.concatenate([values, values], axis=1)
    row, column = doubled.strides
    return np.lib.stride_tricks.as_strided(doubled[:, 1:], (copies, n, n - 1), (row, column, column), writeable=False)


def _skewed(matrix: np.ndarray) -> np.ndarray:
    """[B, N, N - 1] a read-only view whose row ``i`` is ``matrix[:, i, i + 1], ..., matrix[:, i, i - 1]``
    (``matrix`` [B, N, N]): the pairs of ``_rolled``'s order, from a matrix laid twice end to end."""
    copies, n, _ = matrix.shape
    doubled = np.concatenate([matrix, matrix], axis=2)
    copy, row, column = doubled.strides
    view = doubled[:, :, 1:]
    return np.lib.stride_tricks.as_strided(view, (copies, n, n - 1), (copy, row + column, column), writeable=False)


def _others_block(out: np.ndarray, config: ShuttleConfig, views: NetworkViews) -> None:
    """The other vehicles' offsets, ETAs and loads in four planes of N - 1 (``out``: [B, N, 4, N - 1]), each
    written whole in float32: with hundreds of vehicles this block is most of the observation, and a plane
    is one operation on a strided view where interleaved features would be strided writes several times
    slower."""
    motion = views.motion
    for axis, mine in enumerate((views.x, views.y)):
        np.subtract(_rolled(mine), mine[..., None], out=out[:, :, axis])
    eta = out[:, :, 2]
    np.multiply(_skewed(views.travel_to(views.reaches)), np.float32(1 / motion.time_scale), out=eta)
    if views.steps_left.any():  # (none inside an edge: nothing to add)
        np.add(eta, (views.steps_left / motion.time_scale).astype(np.float32)[..., None], out=eta)
    if motion.longest_eta > motion.time_scale:  # an ETA can pass the scale (from inside a slow edge): capped
        np.minimum(eta, np.float32(1), out=eta)
    out[:, :, 3] = _rolled((views.load / config.capacity).astype(np.float32))


def nearest_others(views: NetworkViews, k: int) -> tuple[np.ndarray, np.ndarray]:
    """[B, N, k] twice: the ``k`` other vehicles each vehicle reaches soonest (ETA to the node each is at or
    reaching, ties to the lower vehicle index), the nearest first, and those ETAs in steps. The smallest keys
    ``travel * N + other`` of each row, in int32 where every key fits: the vehicle's own steps left on its
    edge are the same for every other it ranks, so they are added to the k listed only."""
    copies, n = views.node.shape
    if copies == 1 and n * n >= NEAR_FIRST_KEYS:
        keys = _nearest_items(views.motion, views.reaches[0], views.reaches[0], k, True)[None]
        return keys % n, keys // n + views.steps_left[..., None]
    fits = (views.motion.longest_eta + 1) * n < np.iinfo(np.int32).max
    dtype, none = (np.int32, np.iinfo(np.int32).max) if fits else (np.int64, _NONE)
    keys = np.multiply(views.travel_to(views.reaches), dtype(n), dtype=dtype)
    keys += np.arange(n, dtype=dtype)
    keys.reshape(copies, n * n)[:, :: n + 1] = none  # a vehicle is not among its own others
    keys = _smallest(keys, k, none)
    return keys % n, keys // n + views.steps_left[..., None]


def _nearest_block(out: np.ndarray, config: ShuttleConfig, views: NetworkViews) -> None:
    """The ``k`` nearest others' offsets, ETAs and loads in four planes of k (``out``: [B, N, 4, k])."""
    others, eta = nearest_others(views, out.shape[-1])
    flat = _flat(np.arange(others.shape[0])[:, None, None], others, others.shape[1])
    for axis, mine in enumerate((views.x, views.y)):
        out[:, :, axis] = mine.take(flat) - mine[..., None]
    out[:, :, 2] = _capped(eta, views.motion.time_scale)
    out[:, :, 3] = views.load.take(flat) / config.capacity


def stop_targets(state: FleetState, config: ShuttleConfig, views: NetworkViews) -> np.ndarray:
    """[B, N, A] the node each action drives to: hold (the node a vehicle is at, or the end of its edge),
    home, the listed drop-offs, the listed pickups (none for a full vehicle); -1 where there is none."""
    copies, n = views.node.shape
    columns = state.request_columns
    drop_offs = state.destination.take(_flat(views.copies, np.maximum(views.onboard, 0), columns))
    request, listed = views.listed_requests(state)
    pickups = state.origin.take(_flat(views.copies, np.maximum(request, 0), columns))
    room = (views.load < config.capacity)[..., None]
    return np.concatenate(
        [
            views.reaches[..., None],
            np.broadcast_to(state.home, (copies, n))[..., None],
            np.where(views.onboard >= 0, drop_offs, -1),
            np.where(listed & room, pickups, -1),
        ],
        -1,
    )


def global_state(state: FleetState, config: ShuttleConfig, views: NetworkViews) -> np.ndarray:
    """[B, state_size] float32 (the layout in the module's docstring)."""
    motion, horizon = views.motion, config.max_cycles
    copies, n = views.node.shape
    out = np.zeros((copies, state_size(config)), np.float64)
    out[:, 0] = _capped(state.t, horizon)
    vehicles = out[:, 1 : 1 + STATE_VEHICLE_FEATURES * n].reshape(copies, n, STATE_VEHICLE_FEATURES)
    vehicles[..., 0] = np.take(motion.placed[0], state.position)
    vehicles[..., 1] = np.take(motion.placed[1], state.position)
    vehicles[..., 2] = _capped(views.steps_left, motion.time_scale)
    vehicles[..., 3] = views.node >= 0
    vehicles[..., 4] = views.load / config.capacity
    start = 1 + STATE_VEHICLE_FEATURES * n

    k_wait = config.max_waiting_observed
    oldest = views.waiting[:, :k_wait]
    _requests(out[:, start : start + STATE_WAITING_FEATURES * oldest.shape[1]], state, config, motion, oldest, False)
    start += STATE_WAITING_FEATURES * k_wait

    k_on, columns = config.max_onboard_observed, state.request_columns
    seats = state.seats
    taken = seats >= 0
    flat = _flat(views.copies, np.maximum(seats, 0), columns)
    boarded = _smallest(np.where(taken, state.pickup_time.take(flat) * columns + seats, _NONE), k_on)
    listed = boarded != _NONE
    flat = _flat(views.copies, np.where(listed, boarded % columns, 0), columns)
    onboard = out[:, start : start + STATE_ONBOARD_FEATURES * k_on * n].reshape(copies, n, k_on, -1)
    destination = state.destination.take(flat)
    ride = _capped(state.t[:, None, None] - state.pickup_time.take(flat), horizon)
    _write(onboard, listed, *(axis.take(destination) for axis in motion.placed), ride)
    start += STATE_ONBOARD_FEATURES * k_on * n

    k_future = config.state_future_requests
    if k_future:  # the requests still to come, soonest first: the columns after the last made
        future = state.released[:, None] + np.arange(k_future)
        future = np.where(future < state.n_requests[:, None], future, -1)
        _requests(out[:, start:], state, config, motion, future, True)
    return out.astype(np.float32)


def _requests(
    out: np.ndarray, state: FleetState, config: ShuttleConfig, motion: NetworkMotion, slots: np.ndarray, to_come: bool
) -> None:
    """Requests as state() lists them, 6 columns each: waiting ones as present, origin, destination, wait so
    far; ones still to come (``to_come``) as present, steps until made, origin, destination."""
    block = out.reshape(state.copies, slots.shape[1], 1, 6)  # one slot per request: _write's [B, N, k, F]
    flat = _flat(np.arange(state.copies)[:, None], np.maximum(slots, 0), state.request_columns)
    origin, destination = state.origin.take(flat), state.destination.take(flat)
    places = [axis.take(nodes) for nodes in (origin, destination) for axis in motion.placed]
    since_made = (state.t[:, None] - state.request_time.take(flat)) / config.max_cycles
    clock = np.minimum(1.0, -since_made if to_come else since_made)
    values = [clock, *places] if to_come else [*places, clock]
    _write(block, (slots >= 0)[..., None], *(value[..., None] for value in values))
