"""One step of every copy at once on torch tensors: ``masp/envs/fleet/dynamics.py``'s rule and order (drive,
advance the clock, drop off, board, abandon, release), pass for pass, on the grid. Where the numpy core relies
on an order (stable sorts, the drop-off order of the float detour sum) the same order is kept, so that on the
CPU every integer and float is the numpy core's; no Python loop runs over vehicles or copies.
"""

from __future__ import annotations

import torch

from ...shuttle.config import ShuttleConfig
from ..motion import HEADINGS
from .arithmetic import divided
from .state import TorchFleetState


def aimed(state: TorchFleetState, actions: torch.Tensor) -> torch.Tensor:
    """[B, N] the cell each vehicle's action drives to: its stop, or where it is for an action with no stop."""
    target = state.targets.gather(2, actions[..., None])[..., 0]
    return torch.where(target < 0, state.position // HEADINGS, target)


def step(
    state: TorchFleetState, config: ShuttleConfig, next_position: torch.Tensor, target: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One step of every copy toward ``target`` [B, N] on the motion table ``next_position`` [positions, cells];
    ``(done, truncated, rewards)`` [B], [B], [B, N] float64, the rewards added to the returns."""
    cell = state.position // HEADINGS
    state.position = next_position[state.position, target]
    moved = state.position // HEADINGS != cell
    state.distance += moved
    state.empty_distance += moved & (state.load == 0)
    state.t += 1
    cell = state.position // HEADINGS
    _alight(state, config, cell)
    _board(state, config, cell)
    state.load = (state.seats >= 0).sum(-1)
    state.load_steps += state.load
    if config.max_wait is not None:
        abandon(state, config.max_wait)
    release(state)
    done = finished(state)
    truncated = (state.t >= config.max_cycles) & ~done
    reward = rewards(state, config)
    state.returns += reward
    return done, truncated, reward


def _alight(state: TorchFleetState, config: ShuttleConfig, cell: torch.Tensor) -> None:
    seats = state.seats
    occupied = seats >= 0
    flat = state.copy_index[:, None, None] * state.request_columns + torch.where(occupied, seats, 0)
    arriving = occupied & (state.destination.view(-1)[flat] == cell[..., None])
    b, n, s = arriving.nonzero(as_tuple=True)  # by (copy, vehicle), as np.nonzero
    if not len(b):
        return
    p = seats[b, n, s]
    seats[b, n, s] = -1
    _tally(state, config, b, n, p)


def _tally(state: TorchFleetState, config: ShuttleConfig, b: torch.Tensor, n: torch.Tensor, p: torch.Tensor) -> None:
    """Passengers ``p`` of copies ``b`` alight from vehicles ``n``: into the episode's sums and detours."""
    w, t = config.width, state.t[b]
    pickup = state.pickup_time[b, p]
    origin, destination = state.origin[b, p], state.destination[b, p]
    trip = (origin % w - destination % w).abs() + (origin // w - destination // w).abs()
    late = t - pickup > config.max_ride if config.max_ride is not None else torch.zeros_like(t)
    columns = torch.stack([torch.ones_like(t), pickup - state.request_time[b, p], t - pickup, trip, late.long()], 1)
    state.tallies.index_add_(0, b, columns)  # integers: any order gives the same sums
    state.last_dropoff[b] = t
    # The float sum in the per-object env's drop-off order (by copy, vehicle, boarding time, request), added one
    # rank at a time so that each copy's additions happen in that order on any device.
    order = torch.argsort(p, stable=True)
    order = order[torch.argsort(pickup[order], stable=True)]
    order = order[torch.argsort((b * config.n_shuttles + n)[order], stable=True)]
    b, detour = b[order], (t - pickup)[order].double() / trip[order].double()
    rank = torch.arange(len(b), device=b.device) - torch.searchsorted(b, b)
    for r in range(int(rank.max()) + 1):  # the most passengers one copy drops off in one step
        at_rank = rank == r
        state.detours[b[at_rank]] += detour[at_rank]  # one addition per copy: its own order kept


def _board(state: TorchFleetState, config: ShuttleConfig, cell: torch.Tensor) -> None:
    """Greedy in vehicle order: at each (copy, cell), the vehicles' free seats laid end to end in vehicle order
    take the waiting requests there in request order (``dynamics._board`` of the numpy core)."""
    copies, vehicles = cell.shape
    width = int(state.n_waiting.max()) if copies else 0
    if not width:
        return
    cells, device = state.places.count, cell.device
    free = (config.capacity - (state.seats >= 0).sum(-1)).view(-1)
    group = (state.copy_index[:, None] * cells + cell).view(-1)  # each vehicle's (copy, cell)
    order = torch.argsort(group, stable=True)  # vehicles by (copy, cell, index)
    group_sorted = group[order]
    seats_after = torch.cumsum(free[order], 0)
    seats_before = seats_after - free[order]

    occupied = torch.zeros(copies * cells, dtype=torch.bool, device=device)
    occupied[group] = True
    waiting = state.waiting[:, :width]
    row = state.copy_index[:, None]
    origin_group = row * cells + state.origin.view(-1)[row * state.request_columns + waiting.clamp(min=0)]
    b, column = ((waiting >= 0) & occupied[origin_group]).nonzero(as_tuple=True)  # in (copy, request) order
    if not len(b):
        return
    wanted = origin_group[b, column]
    first = torch.searchsorted(group_sorted, wanted)
    last = torch.searchsorted(group_sorted, wanted, right=True) - 1
    within = torch.argsort(wanted, stable=True)  # candidates by (copy, cell), request order kept
    b, column, wanted, first, last = b[within], column[within], wanted[within], first[within], last[within]
    rank = torch.arange(len(wanted), device=device) - torch.searchsorted(wanted, wanted)
    seat_number = seats_before[first] + rank  # in the row of seats laid end to end
    boards = seat_number < seats_after[last]
    b, column, seat_number = b[boards], column[boards], seat_number[boards]
    if not len(b):
        return
    taker = torch.searchsorted(seats_after, seat_number, right=True)  # the sorted vehicle whose seats hold it
    n = order[taker] % vehicles
    free_slots = torch.argsort((state.seats[b, n] >= 0).to(torch.int8), dim=-1, stable=True)  # free seats first
    slot = free_slots[torch.arange(len(b), device=device), seat_number - seats_before[taker]]
    p = waiting[b, column]
    state.seats[b, n, slot] = p
    state.pickup_time[b, p] = state.t[b]
    _leave_waiting(state, b, column, width)


def _leave_waiting(state: TorchFleetState, b: torch.Tensor, column: torch.Tensor, width: int) -> None:
    """Take the boarded (``b`` ascending) out of the waiting lists, the rest closing up in request order."""
    new_row = torch.ones(len(b), dtype=torch.bool, device=b.device)
    new_row[1:] = b[1:] != b[:-1]
    rows, row_of = b[new_row], torch.cumsum(new_row, 0) - 1
    lists = state.waiting[rows, :width]
    keep = lists >= 0
    keep[row_of, column] = False
    order = torch.argsort((~keep).to(torch.int8), dim=1, stable=True)  # those staying first, in their order
    state.waiting[rows, :width] = torch.where(keep, lists, -1).gather(1, order)
    state.n_waiting -= torch.bincount(b, minlength=state.copies)


def abandon(state: TorchFleetState, max_wait: int) -> None:
    """Waiting requests made ``max_wait`` or more steps ago leave unserved (the first entries of each list)."""
    oldest = state.waiting[:, 0]
    deadline = state.t - max_wait
    expired = (oldest >= 0) & (state.request_time.gather(1, oldest.clamp(min=0)[:, None])[:, 0] <= deadline)
    rows = expired.nonzero()[:, 0]
    if not len(rows):
        return
    width = int(state.n_waiting[rows].max())
    lists = state.waiting[rows, :width]
    made = state.request_time[rows].gather(1, lists.clamp(min=0))
    leaving = ((lists >= 0) & (made <= deadline[rows, None])).sum(1)
    shifted = torch.arange(width, device=rows.device) + leaving[:, None]
    kept = lists.gather(1, shifted.clamp(max=width - 1))
    state.waiting[rows, :width] = torch.where(shifted < width, kept, -1)
    state.n_waiting[rows] -= leaving
    state.abandoned[rows] += leaving


def release(state: TorchFleetState) -> None:
    """Requests made at or before each copy's clock join the end of its waiting list, in request order."""
    copies = state.copy_index
    made = torch.searchsorted(state.due.view(-1), copies * state.due_span + state.t, right=True)
    made -= copies * state.request_columns
    new = made - state.released
    total = int(new.sum())
    if total:
        b = torch.repeat_interleave(copies, new)
        j = torch.arange(total, device=copies.device) - (torch.cumsum(new, 0) - new)[b]
        state.waiting[b, state.n_waiting[b] + j] = state.released[b] + j
        state.n_waiting += new
    state.released = made


def finished(state: TorchFleetState) -> torch.Tensor:
    """[B] every request made and nobody waiting or on board."""
    riding = (state.seats >= 0).flatten(1).any(1)
    return (state.released == state.n_requests) & (state.n_waiting == 0) & ~riding


def rewards(state: TorchFleetState, config: ShuttleConfig) -> torch.Tensor:
    """[B, N] float64 the service reward, summed in the per-object env's order."""
    scale = config.service_reward_scale
    own = -scale * (state.seats >= 0).sum(-1).double()  # each vehicle's riders
    waiting = -scale * state.n_waiting.double()
    if config.reward_sharing == "team":
        total = torch.cumsum(own, 1)[:, -1] + waiting  # left to right, as Python's sum
        return total[:, None].expand(-1, config.n_shuttles).clone()
    return own + divided(waiting, config.n_shuttles, torch.float64)[:, None]
