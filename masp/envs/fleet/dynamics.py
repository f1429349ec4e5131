"""One step of every copy at once, in the per-object env's order (``masp/envs/shuttle/dynamics.py``).

Every vehicle drives one step toward the stop its action names, the clock advances, passengers whose
destination is their vehicle's cell alight, then waiting passengers board at their origin (the
lowest-indexed vehicle there with a free seat first, each taking the waiting requests in request order),
those still waiting ``max_wait`` steps after their request leave unserved (abandoned), and the requests made
by the new time join the waiting list. No Python loop runs over vehicles or passengers,
and no pass reads the requests already served or still to come (``state.py``).
"""

from __future__ import annotations

import numpy as np

from ..shuttle.config import ShuttleConfig
from .motion import HEADINGS, Motion
from .network_motion import NetworkMotion
from .state import FleetState


def aimed(state: FleetState, motion: Motion | NetworkMotion, actions: np.ndarray) -> np.ndarray:
    """[B, N] the place each vehicle's action drives to: its stop, or for an action with no stop where the
    vehicle is (on a network, the node its edge reaches): it holds."""
    copies, vehicles = np.indices(actions.shape, sparse=True)
    target = state.targets[copies, vehicles, actions]
    if isinstance(motion, NetworkMotion):
        return np.where(target < 0, motion.reaches.take(state.position), target)
    return np.where(target < 0, state.position // HEADINGS, target)


def step(
    state: FleetState, config: ShuttleConfig, motion: Motion | NetworkMotion, target: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of every copy toward ``target`` [B, N] (``aimed``), in the per-object env's order: drive,
    advance the clock, drop off and pick up, abandon (with ``max_wait``), release the new requests; the rewards
    added to the returns.
    ``(done, truncated, rewards)``: [B] every request served, [B] out of time and not done, [B, N]. The one
    step rule both faces play."""
    if isinstance(motion, NetworkMotion):
        drive_on_network(state, motion, target)
        state.t += 1
        serve(state, config, motion.node_at.take(state.position))
    else:
        drive(state, motion, target)
        state.t += 1
        serve(state, config)
    if config.max_wait is not None:
        abandon(state, config.max_wait)
    release(state)
    done = finished(state)
    truncated = (state.t >= config.max_cycles) & ~done
    reward = rewards(state, config)
    state.returns += reward
    return done, truncated, reward


def drive(state: FleetState, motion: Motion, target: np.ndarray) -> None:
    """Each vehicle steps toward its ``target`` cell [B, N]; a step begun with nobody on board is empty."""
    cell = state.position // HEADINGS
    state.position = motion.next_position[state.position, target].astype(np.int64)
    moved = state.position // HEADINGS != cell
    state.distance += moved
    state.empty_distance += moved & (state.load == 0)


def drive_on_network(state: FleetState, motion: NetworkMotion, target: np.ndarray) -> None:
    """Each vehicle steps toward its ``target`` node [B, N] under the network's rule (``network_motion``): one
    aimed at the node its edge reaches finishes its edge, or stays at its node."""
    position = motion.step(state.position, target)
    moved = position != state.position
    state.distance += moved  # steps driven along edges
    state.empty_distance += moved & (state.load == 0)
    state.position = position


def serve(state: FleetState, config: ShuttleConfig, where: np.ndarray | None = None) -> None:
    """Drop-offs, then pickups, at every vehicle's place at the (already advanced) clock: ``where`` [B, N]
    (a network's node, -1 inside an edge: no service there), the grid's cell when None."""
    cell = state.position // HEADINGS if where is None else where
    _alight(state, config, cell)
    _board(state, config, cell, inside_edges=where is not None)
    state.load = (state.seats >= 0).sum(-1)
    state.load_steps += state.load


def _alight(state: FleetState, config: ShuttleConfig, cell: np.ndarray) -> None:
    seats = state.seats
    occupied = seats >= 0
    copies = np.arange(state.copies)[:, None, None]
    flat = copies * state.request_columns + np.where(occupied, seats, 0)
    arriving = occupied & (state.destination.take(flat) == cell[..., None])
    b, n, s = np.nonzero(arriving)  # by (copy, vehicle)
    p = seats[b, n, s]
    seats[b, n, s] = -1
    _tally(state, config, b, n, p)


def _tally(state: FleetState, config: ShuttleConfig, b: np.ndarray, n: np.ndarray, p: np.ndarray) -> None:
    """Passengers ``p`` of copies ``b`` alight now from vehicles ``n`` (by copy and vehicle): into the
    episode's sums (the metrics read nothing else), in the order of ``state.py``'s ``TALLIES``, and their
    detours."""
    if not len(b):
        return
    w, t, travel = config.width, state.t[b], state.places.travel
    pickup = state.pickup_time[b, p]
    origin, destination = state.origin[b, p], state.destination[b, p]
    if travel is None:  # the grid: Manhattan trips
        trip = np.abs(origin % w - destination % w) + np.abs(origin // w - destination // w)
    else:
        trip = travel.take(origin * state.places.width + destination)
    late = t - pickup > config.max_ride if config.max_ride is not None else np.zeros_like(t)
    np.add.at(
        state.tallies, b, np.stack([np.ones_like(t), pickup - state.request_time[b, p], t - pickup, trip, late], 1)
    )
    state.last_dropoff[b] = t
    # The float sum in the per-object env's drop-off order (its vehicles in turn, each's riders in boarding
    # order): np.add.at adds in the order given, so the sum is the same to the last bit.
    order = np.lexsort((p, pickup, n, b)) if len(b) > 1 else slice(None)
    np.add.at(state.detours, b[order], ((t - pickup) / trip)[order])


def _board(state: FleetState, config: ShuttleConfig, cell: np.ndarray, inside_edges: bool = False) -> None:
    """Greedy in vehicle order, as the per-object env boards: at each (copy, cell), the vehicles' free seats
    laid end to end in vehicle order take the waiting requests there in request order. With
    ``inside_edges``, a vehicle at a cell below 0 (inside an edge) offers no seat."""
    copies, vehicles = cell.shape
    width = state.n_waiting.max(initial=0)
    if not width:
        return
    cells = state.places.count
    free = config.capacity - (state.seats >= 0).sum(-1)
    if inside_edges:
        free = np.where(cell >= 0, free, 0)
        cell = np.maximum(cell, 0)
    group = (np.arange(copies)[:, None] * cells + cell).ravel()  # each vehicle's (copy, cell)
    order = np.argsort(group, kind="stable")  # vehicles by (copy, cell, index)
    group_sorted = group[order]
    seats_after = np.cumsum(free.ravel()[order])
    seats_before = seats_after - free.ravel()[order]

    occupied = np.zeros(copies * cells, bool)
    occupied[group] = True
    waiting = state.waiting[:, :width]
    listed = waiting >= 0
    row = np.arange(copies)[:, None]
    origin_group = row * cells + state.origin.take(row * state.request_columns + np.maximum(waiting, 0))
    b, column = np.nonzero(listed & occupied[origin_group])  # in (copy, request) order
    wanted = origin_group[b, column]
    first = np.searchsorted(group_sorted, wanted, "left")
    last = np.searchsorted(group_sorted, wanted, "right") - 1
    within = np.argsort(wanted, kind="stable")  # candidates by (copy, cell), request order kept
    b, column, wanted, first, last = b[within], column[within], wanted[within], first[within], last[within]
    rank = np.arange(len(wanted)) - np.searchsorted(wanted, wanted, "left")
    seat_number = seats_before[first] + rank  # in the row of seats laid end to end
    boards = seat_number < seats_after[last]
    b, column, seat_number = b[boards], column[boards], seat_number[boards]
    taker = np.searchsorted(seats_after, seat_number, "right")  # the sorted vehicle whose seats hold it
    n = order[taker] % vehicles
    free_slots = np.argsort(state.seats[b, n] >= 0, axis=-1, kind="stable")  # free seats first
    slot = free_slots[np.arange(len(b)), seat_number - seats_before[taker]]
    p = waiting[b, column]
    state.seats[b, n, slot] = p
    state.pickup_time[b, p] = state.t[b]
    _leave_waiting(state, b, column, width)


def _leave_waiting(state: FleetState, b: np.ndarray, column: np.ndarray, width: int) -> None:
    """Take the boarded (``b``, ``column``, ``b`` ascending: boarding goes copy by copy) out of the waiting
    lists, the rest closing up in request order."""
    if not len(b):
        return
    new_row = np.empty(len(b), bool)
    new_row[0] = True
    np.not_equal(b[1:], b[:-1], out=new_row[1:])
    rows, row_of = b[new_row], np.cumsum(new_row) - 1  # only the lists someone left (np.unique sorts: slower)
    lists = state.waiting[rows, :width]
    keep = lists >= 0
    keep[row_of, column] = False
    order = np.argsort(~keep, axis=1, kind="stable")  # those staying first, in their order
    state.waiting[rows, :width] = np.take_along_axis(np.where(keep, lists, -1), order, 1)
    state.n_waiting -= np.bincount(b, minlength=state.copies)


def abandon(state: FleetState, max_wait: int) -> None:
    """Waiting requests made ``max_wait`` or more steps ago leave unserved, counted in ``abandoned``. A
    waiting list is in request order, so in request-time order: those leaving are its first entries, and the
    lists where the first entry stays are not read further."""
    if not state.n_waiting.any():
        return
    copies = np.arange(state.copies)
    oldest = state.waiting[:, 0]
    deadline = state.t - max_wait  # a request made at or before it has waited max_wait steps
    expired = (oldest >= 0) & (state.request_time[copies, np.maximum(oldest, 0)] <= deadline)
    rows = np.flatnonzero(expired)
    if not len(rows):
        return
    width = int(state.n_waiting[rows].max())
    lists = state.waiting[rows, :width]
    made = state.request_time[rows[:, None], np.maximum(lists, 0)]
    leaving = ((lists >= 0) & (made <= deadline[rows, None])).sum(1)
    shifted = np.arange(width) + leaving[:, None]  # each entry's column after those leaving close up
    kept = np.take_along_axis(lists, np.minimum(shifted, width - 1), 1)
    state.waiting[rows, :width] = np.where(shifted < width, kept, -1)
    state.n_waiting[rows] -= leaving
    state.abandoned[rows] += leaving


def release(state: FleetState) -> None:
    """Requests made at or before each copy's clock join the end of its waiting list, in request order. One
    binary search over every copy's ``due`` keys finds how many are made; only the new ones are read."""
    copies = np.arange(state.copies)
    made = np.searchsorted(state.due.ravel(), copies * state.due_span + state.t, "right")
    made -= copies * state.request_columns
    new = made - state.released
    total = int(new.sum())
    if not total:
        return
    b = np.repeat(copies, new)
    j = np.arange(total) - (np.cumsum(new) - new)[b]
    state.waiting[b, state.n_waiting[b] + j] = state.released[b] + j
    state.n_waiting += new
    state.released = made


def finished(state: FleetState) -> np.ndarray:
    """[B] every request made and nobody waiting or on board."""
    riding = (state.seats >= 0).any((1, 2))
    return (state.released == state.n_requests) & (state.n_waiting == 0) & ~riding


def rewards(state: FleetState, config: ShuttleConfig) -> np.ndarray:
    """[B, N] the service reward, summed in the per-object env's order so that the floats are the same."""
    scale = config.service_reward_scale
    own = -scale * (state.seats >= 0).sum(-1)  # each vehicle's riders
    waiting = -scale * state.n_waiting
    if config.reward_sharing == "team":
        total = np.cumsum(own, axis=1)[:, -1] + waiting  # Python's sum: left to right
        return np.repeat(total[:, None], config.n_shuttles, axis=1)
    return own + (waiting / config.n_shuttles)[:, None]
