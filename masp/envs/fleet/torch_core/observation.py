"""The full observation, the stop targets and masks, and ``state()`` of every copy on torch tensors: the numpy
core's ``observation.py`` pass for pass, reading the same lookup tables (moved to the device once), so that on
the CPU the floats are the numpy core's bit for bit (up to the sign of a zero offset)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import torch

from ...shuttle.config import ShuttleConfig
from ...shuttle.observation import state_size
from ..motion import HEADINGS
from ..observation import _LAST, _NONE, SHIFT, _relative
from .arithmetic import divided
from .state import TorchFleetState


@dataclass(frozen=True)
class _Tables:
    """``observation._relative``'s lookups on a device: the offsets as [indices + 1, 2] float32 rows (the last
    (0, 0)), the vehicle's own floats as [positions, 6]."""

    base: torch.Tensor
    key: torch.Tensor
    centre: int
    per_heading: int
    offset: torch.Tensor
    distance: torch.Tensor
    own: torch.Tensor


@functools.cache
def _tables(width: int, height: int, device: torch.device) -> _Tables:
    relative = _relative(width, height)

    def moved(array) -> torch.Tensor:
        return torch.from_numpy(array.copy()).to(device)

    offset = relative.offset.view("float32").reshape(-1, 2)
    own = relative.own.view("float32").reshape(len(relative.own), -1)
    return _Tables(
        moved(relative.base),
        moved(relative.key),
        relative.centre,
        relative.per_heading,
        moved(offset),
        moved(relative.distance),
        moved(own),
    )


def _smallest(keys: torch.Tensor, k: int, empty: int) -> torch.Tensor:
    """The ``k`` smallest keys of each row of the last axis, in order (``empty`` after the row's own)."""
    if keys.shape[-1] < k:
        pad = torch.full((*keys.shape[:-1], k - keys.shape[-1]), empty, dtype=keys.dtype, device=keys.device)
        keys = torch.cat([keys, pad], -1)
    return torch.topk(keys, k, dim=-1, largest=False, sorted=True).values


class Views:
    """One step's listings, derived from the state once and shared by the observation, targets and state()."""

    def __init__(self, state: TorchFleetState, config: ShuttleConfig) -> None:
        self.tables = tables = _tables(config.width, config.height, state.device)
        self.copies = state.copy_index[:, None, None]
        self.position = state.position
        self.cell = state.position // HEADINGS  # [B, N]
        self.heading = state.position % HEADINGS
        self.x, self.y = self.cell % config.width, self.cell // config.width
        self.base = tables.base[state.position]  # [B, N] each vehicle as an observer
        self.load = (state.seats >= 0).sum(-1)
        self.onboard = self._listed_onboard(state, config)
        self.waiting = state.waiting[:, : max(1, int(state.n_waiting.max()) if state.copies else 0)]  # [B, W]
        self.nearest = self._listed_waiting(state, config)  # [B, N, k_wait] columns of ``waiting``, -1 for none

    def _listed_onboard(self, state: TorchFleetState, config: ShuttleConfig) -> torch.Tensor:
        """[B, N, k_on] the onboard requests listed: nearest drop-off first, ties to the earlier boarded."""
        seats, columns = state.seats, state.request_columns
        taken = seats >= 0
        flat = self.copies * columns + torch.where(taken, seats, 0)
        destination = state.destination.view(-1)[flat]
        distance = self.tables.distance[self.base[..., None] + self.tables.key[destination]].long()
        boarded = state.pickup_time.view(-1)[flat] * columns + seats
        keys = torch.where(taken, (distance >> SHIFT) * ((config.max_cycles + 1) * columns) + boarded, _NONE)
        keys = _smallest(keys, config.max_onboard_observed, _NONE)
        return torch.where(keys == _NONE, -1, keys % columns)

    def _listed_waiting(self, state: TorchFleetState, config: ShuttleConfig) -> torch.Tensor:
        """[B, N, k_wait] the columns of the waiting lists each vehicle lists (nearest origin, ties to the
        earlier request), -1 for none."""
        width = self.waiting.shape[1]
        listed = self.waiting >= 0
        origin = state.origin.view(-1)[self.copies[..., 0] * state.request_columns + self.waiting.clamp(min=0)]
        column = torch.arange(width, dtype=torch.int32, device=listed.device)
        order = torch.where(listed, column, _LAST)  # [B, W]: ties to the earlier request
        where = self.base[..., None] + self.tables.key[origin][:, None, :]
        keys = _smallest(self.tables.distance[where] + order[:, None], config.max_waiting_observed, int(_LAST))
        return torch.where(keys >= _LAST, -1, keys & ((1 << SHIFT) - 1)).long()

    def seen(self, cells: torch.Tensor, listed: torch.Tensor) -> torch.Tensor:
        """[B, N, ..., 2] ``cells`` (at [B, N, ...]) as each observer sees them: (ahead, right) over the side,
        float32; (0, 0) where not ``listed``."""
        base = self.base.reshape(*self.base.shape, *(1,) * (cells.ndim - 2))
        index = torch.where(listed, base + self.tables.key[cells], len(self.tables.offset) - 1)
        return self.tables.offset[index]


def full_observations(state: TorchFleetState, config: ShuttleConfig, views: Views) -> torch.Tensor:
    """[B, N, observation_size] float32: own block, listed onboard, listed waiting, the other vehicles, each
    block built whole and the blocks laid end to end (``shuttle.observation``'s layout)."""
    copies, n = views.cell.shape
    t, horizon = state.t, config.max_cycles
    f64 = torch.float64
    load = divided(views.load, config.capacity, f64).float()
    clock = divided(t, horizon, f64).float()[:, None].expand(copies, n)
    own = torch.cat([views.tables.own[views.position], load[..., None], clock[..., None]], -1)

    listed = views.onboard >= 0
    flat = views.copies * state.request_columns + views.onboard.clamp(min=0)
    ride = divided(t[:, None, None] - state.pickup_time.view(-1)[flat], horizon, f64).clamp(max=1.0).float()
    seen = views.seen(state.destination.view(-1)[flat], listed)
    onboard = torch.cat([listed[..., None].float(), seen, torch.where(listed, ride, 0.0)[..., None]], -1)
    blocks = [own, onboard.flatten(2), _waiting_block(state, config, views).flatten(2)]

    if n > 1:  # the others in a fixed order relative to the observer: offset and load
        device = t.device
        others = (torch.arange(n, device=device)[:, None] + torch.arange(1, n, device=device)[None, :]) % n
        where = views.tables.offset[views.base[..., None] + views.tables.key[views.cell][:, others]]
        blocks.append(torch.cat([where, load[:, others][..., None]], -1).flatten(2))
    return torch.cat(blocks, -1)


def _waiting_block(state: TorchFleetState, config: ShuttleConfig, views: Views) -> torch.Tensor:
    """[B, N, k_wait, 6] per listed waiting request: present, its origin as seen, its trip as seen, its wait
    so far."""
    tables, width = views.tables, views.waiting.shape[1]
    slots = views.copies[..., 0] * state.request_columns + views.waiting.clamp(min=0)  # [B, W]
    origin, destination = state.origin.view(-1)[slots], state.destination.view(-1)[slots]
    trip = tables.key[destination] - tables.key[origin] + tables.centre  # [B, W]
    wait = divided(state.t[:, None] - state.request_time.view(-1)[slots], config.max_cycles, torch.float32)
    wait = wait.clamp(max=1.0)
    listed = views.nearest >= 0
    column = views.copies * width + views.nearest.clamp(min=0)  # [B, N, k]
    trip_index = (views.heading * tables.per_heading)[..., None] + trip.view(-1)[column]
    trip_index = torch.where(listed, trip_index, len(tables.offset) - 1)
    present = listed[..., None].float()
    waited = torch.where(listed, wait.view(-1)[column], 0.0)[..., None]
    return torch.cat([present, views.seen(origin.view(-1)[column], listed), tables.offset[trip_index], waited], -1)


def stop_targets(state: TorchFleetState, config: ShuttleConfig, views: Views) -> torch.Tensor:
    """[B, N, A] the cell each action drives to: hold, home, the listed drop-offs, the listed pickups (none for
    a full vehicle); -1 where there is nothing to drive to."""
    copies, n = views.cell.shape
    columns = state.request_columns
    drop_offs = state.destination.view(-1)[views.copies * columns + views.onboard.clamp(min=0)]
    width = views.waiting.shape[1]
    slots = views.waiting.reshape(-1)[views.copies * width + views.nearest.clamp(min=0)]
    pickups = state.origin.view(-1)[views.copies * columns + slots.clamp(min=0)]
    room = (views.load < config.capacity)[..., None]
    return torch.cat(
        [
            views.cell[..., None],
            state.home.expand(copies, n)[..., None],
            torch.where(views.onboard >= 0, drop_offs, -1),
            torch.where((views.nearest >= 0) & room, pickups, -1),
        ],
        -1,
    )


def global_state(state: TorchFleetState, config: ShuttleConfig, views: Views) -> torch.Tensor:
    """[B, state_size] float32, the per-object env's ``state()`` of every copy."""
    w, h, horizon = config.width, config.height, config.max_cycles
    copies, n = views.cell.shape
    f64 = torch.float64
    out = torch.zeros((copies, state_size(config)), dtype=f64, device=state.t.device)
    out[:, 0] = divided(state.t, horizon, f64).clamp(max=1.0)
    vehicles = out[:, 1 : 1 + 7 * n].unflatten(-1, (n, 7))
    vehicles[..., 0], vehicles[..., 1] = divided(views.x, w, f64), divided(views.y, h, f64)
    vehicles[..., 2:6] = torch.nn.functional.one_hot(views.heading, HEADINGS).to(f64)
    vehicles[..., 6] = divided(views.load, config.capacity, f64)
    start = 1 + 7 * n

    k_wait = config.max_waiting_observed
    oldest = views.waiting[:, :k_wait]
    _requests(out[:, start : start + 6 * oldest.shape[1]], state, config, oldest, to_come=False)
    start += 6 * k_wait

    k_on = config.max_onboard_observed
    onboard = out[:, start : start + 4 * k_on * n].unflatten(-1, (n, k_on, 4))
    seats, columns = state.seats, state.request_columns
    taken = seats >= 0
    flat = views.copies * columns + seats.clamp(min=0)
    boarded = _smallest(torch.where(taken, state.pickup_time.view(-1)[flat] * columns + seats, _NONE), k_on, _NONE)
    listed = boarded != _NONE
    flat = views.copies * columns + torch.where(listed, boarded % columns, 0)
    destination, pickup = state.destination.view(-1)[flat], state.pickup_time.view(-1)[flat]
    ride = divided(state.t[:, None, None] - pickup, horizon, f64).clamp(max=1.0)
    onboard[..., 0] = listed
    onboard[..., 1] = torch.where(listed, divided(destination % w, w, f64), 0.0)
    onboard[..., 2] = torch.where(listed, divided(destination // w, h, f64), 0.0)
    onboard[..., 3] = torch.where(listed, ride, 0.0)
    start += 4 * k_on * n

    k_future = config.state_future_requests
    if k_future:  # the requests still to come, soonest first: the columns after the last made
        future = state.released[:, None] + torch.arange(k_future, device=out.device)
        future = torch.where(future < state.n_requests[:, None], future, -1)
        _requests(out[:, start:], state, config, future, to_come=True)
    return out.float()


def _requests(
    out: torch.Tensor, state: TorchFleetState, config: ShuttleConfig, slots: torch.Tensor, to_come: bool
) -> None:
    """Requests as state() lists them, 6 columns each: waiting ones as present, origin, destination, wait so
    far; ones still to come (``to_come``) as present, steps until made, origin, destination."""
    w, h, f64 = config.width, config.height, torch.float64
    block = out.unflatten(-1, (slots.shape[1], 6))
    listed = slots >= 0
    flat = state.copy_index[:, None] * state.request_columns + slots.clamp(min=0)
    origin, destination = state.origin.view(-1)[flat], state.destination.view(-1)[flat]
    cells = (
        divided(origin % w, w, f64),
        divided(origin // w, h, f64),
        divided(destination % w, w, f64),
        divided(destination // w, h, f64),
    )
    since_made = divided(state.t[:, None] - state.request_time.view(-1)[flat], config.max_cycles, f64)
    values = (1.0, (-since_made).clamp(max=1.0), *cells) if to_come else (1.0, *cells, since_made.clamp(max=1.0))
    for column, value in enumerate(values):
        block[..., column] = torch.where(listed, value, 0.0)
