"""One step of every copy at once, in the per-object env's order (``masp/envs/shuttle/dynamics.py``).

Every vehicle drives one step toward the stop its action names, the clock advances, passengers whose
destination is their vehicle's cell alight, then waiting passengers board at their origin (the
lowest-indexed vehicle there with a free seat first, each taking the waiting requests in request order),
and the requests made by the new time join the waiting list. No Python loop runs over vehicles or passengers.
"""

from __future__ import annotations

import numpy as np

from ..shuttle.config import ShuttleConfig
from .motion import HEADINGS, Motion
from .state import ONBOARD, SERVED, UNRELEASED, WAITING, FleetState


def drive(state: FleetState, motion: Motion, actions: np.ndarray) -> None:
    """Each vehicle steps toward its action's target (an action with no target holds)."""
    copies, vehicles = np.indices(actions.shape, sparse=True)
    cell = state.position // HEADINGS
    target = state.targets[copies, vehicles, actions]
    target = np.where(target < 0, cell, target)
    state.position = motion.next_position[state.position, target].astype(np.int64)
    state.distance += state.position // HEADINGS != cell


def serve(state: FleetState, config: ShuttleConfig) -> None:
    """Drop-offs, then pickups, at every vehicle's cell at the (already advanced) clock."""
    cell = state.position // HEADINGS
    _alight(state, cell)
    _board(state, config, cell)
    state.load_steps += (state.seats >= 0).sum(-1)


def _alight(state: FleetState, cell: np.ndarray) -> None:
    seats = state.seats
    occupied = seats >= 0
    copies = np.arange(state.copies)[:, None, None]
    arriving = occupied & (state.destination[copies, np.where(occupied, seats, 0)] == cell[..., None])
    b, n, s = np.nonzero(arriving)
    p = seats[b, n, s]
    state.status[b, p] = SERVED
    state.dropoff_time[b, p] = state.t[b]
    seats[b, n, s] = -1


def _board(state: FleetState, config: ShuttleConfig, cell: np.ndarray) -> None:
    """Greedy in vehicle order, as the per-object env boards: at each (copy, cell), the vehicles' free seats
    laid end to end in vehicle order take the waiting requests there in request order."""
    copies, vehicles = cell.shape
    cells = config.width * config.height
    free = config.capacity - (state.seats >= 0).sum(-1)
    group = (np.arange(copies)[:, None] * cells + cell).ravel()  # each vehicle's (copy, cell)
    order = np.argsort(group, kind="stable")  # vehicles by (copy, cell, index)
    group_sorted = group[order]
    seats_after = np.cumsum(free.ravel()[order])
    seats_before = seats_after - free.ravel()[order]

    occupied = np.zeros(copies * cells, bool)
    occupied[group] = True
    origin_group = np.arange(copies)[:, None] * cells + state.origin  # [B, P] (an EMPTY slot's is never read)
    b, p = np.nonzero((state.status == WAITING) & occupied[np.maximum(origin_group, 0)])  # in (copy, request) order
    wanted = origin_group[b, p]
    first = np.searchsorted(group_sorted, wanted, "left")
    last = np.searchsorted(group_sorted, wanted, "right") - 1
    within = np.argsort(wanted, kind="stable")  # candidates by (copy, cell), request order kept
    b, p, wanted, first, last = b[within], p[within], wanted[within], first[within], last[within]
    rank = np.arange(len(wanted)) - np.searchsorted(wanted, wanted, "left")
    seat_number = seats_before[first] + rank  # in the row of seats laid end to end
    boards = seat_number < seats_after[last]
    b, p, seat_number = b[boards], p[boards], seat_number[boards]
    taker = np.searchsorted(seats_after, seat_number, "right")  # the sorted vehicle whose seats hold it
    n = order[taker] % vehicles
    free_slots = np.argsort(state.seats[b, n] >= 0, axis=-1, kind="stable")  # free seats first
    slot = free_slots[np.arange(len(b)), seat_number - seats_before[taker]]
    state.seats[b, n, slot] = p
    state.status[b, p] = ONBOARD
    state.pickup_time[b, p] = state.t[b]
    state.vehicle[b, p] = n


def release(state: FleetState) -> None:
    """Requests made at or before each copy's clock join its waiting list."""
    made = (state.status == UNRELEASED) & (state.request_time <= state.t[:, None])
    state.status[made] = WAITING


def finished(state: FleetState) -> np.ndarray:
    """[B] every request made and nobody waiting or on board."""
    return ~((state.status >= UNRELEASED) & (state.status <= ONBOARD)).any(1)


def rewards(state: FleetState, config: ShuttleConfig) -> np.ndarray:
    """[B, N] the service reward, summed in the per-object env's order so that the floats are the same."""
    scale = config.service_reward_scale
    own = -scale * (state.seats >= 0).sum(-1)  # each vehicle's riders
    waiting = -scale * (state.status == WAITING).sum(1)
    if config.reward_sharing == "team":
        total = np.cumsum(own, axis=1)[:, -1] + waiting  # Python's sum: left to right
        return np.repeat(total[:, None], config.n_shuttles, axis=1)
    return own + (waiting / config.n_shuttles)[:, None]
