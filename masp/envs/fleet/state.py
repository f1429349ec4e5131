"""The state of B independent copies of a stop-action fleet, as arrays with named axes.

Axes: ``B`` copies, ``N`` vehicles, ``S`` seats (the capacity), ``R`` request columns, ``A`` actions. Request
``r`` of copy ``b`` is that episode's ``r``-th request (by request time, as the per-object env numbers them);
``R`` is the most requests any copy's episode has had (at most ``MAX_REQUESTS``, 100,000), grown at a reset
with its memory estimated first.

A step reads only the live passengers, so that its cost grows with B·N and the passengers waiting or riding,
not with the requests served or still to come: the waiting list (``waiting``, in request order, as the
per-object env keeps it) and the seats hold request numbers, and a request's columns are read through them;
the requests to come are found by one binary search of ``due`` and read from the pointer ``released`` on; a
passenger who alights is tallied into the episode's sums and its columns are not read again. The waiting list
has a slot per request column (no list can outgrow its episode's requests, so it never grows mid-episode), of
which a step reads the first ``n_waiting.max()``. Cells are ``x + width * y``; a position is
``cell * 4 + heading`` (``motion.py``). On a road network (``Places``) a cell is a node and a position a node or
a point inside an edge (``network_motion.py``). Times are steps; -1 marks "not yet" or "none".

==================  ==========  =============================================================================
array               axes        what
==================  ==========  =============================================================================
``t``               [B]         the clock
``n_requests``      [B]         requests of the episode (made or not)
``released``        [B]         requests made so far: the next to come is column ``released``
``n_waiting``       [B]         passengers waiting
``served``          [B]         passengers served, and the sums over them, tallied as they alight (views of
                                the columns of ``tallies`` [B, 5]):
``wait_steps``      [B]         waits,
``ride_steps``      [B]         rides,
``trip_cells``      [B]         Manhattan trip lengths (on a network: shortest travel times),
``late_rides``      [B]         rides longer than ``max_ride``
``detours``         [B]         the sum of the served passengers' ride / trip travel time, float, added in the
                                per-object env's drop-off order (vehicle by vehicle, each in boarding order)
                                so that the float sum is the same
``abandoned``       [B]         requests that left after waiting ``max_wait`` steps
``last_dropoff``    [B]         the step of the last drop-off, -1 before the first
``position``        [B, N]      each vehicle's cell and heading (on a network: its node or edge point)
``distance``        [B, N]      cells driven this episode (on a network: steps along edges)
``empty_distance``  [B, N]      of them, those begun with nobody on board
``load``            [B, N]      the passengers on board now: written where the seats change in a step (the
                                service), so that the next move reads what it begins with
``load_steps``      [B, N]      sum over steps of the passengers on board
``returns``         [B, N]      rewards summed this episode
``seats``           [B, N, S]   the request in each seat, -1 when free (seat order means nothing: boarding
                                order is (pickup time, request))
``waiting``         [B, R]      the waiting requests in request order, -1 after the first ``n_waiting``
``origin``          [B, R]      pickup cell
``destination``     [B, R]      drop-off cell
``request_time``    [B, R]      step the request is made
``pickup_time``     [B, R]      step it boarded (written as it boards, read only while it rides)
``due``             [B, R]      ``b * (max_cycles + 2) + min(request_time, max_cycles + 1)``, and
                                ``b * (max_cycles + 2) + max_cycles + 1`` past the copy's requests: sorted as
                                one raveled array, so that one binary search finds what every copy has made
``targets``         [B, N, A]   the cell each action drives to now, -1 for none (the action mask is >= 0)
==================  ==========  ============================================================================="""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from masp.core import validation
from masp.demand import NodeDemand

from ..shuttle.config import ShuttleConfig
from ..shuttle.observation import observation_size, state_size
from .demand import draw_trips, node_demand_trips, request_times
from .motion import HEADINGS

REQUEST_ARRAYS = ("origin", "destination", "request_time", "pickup_time")
TALLIES = ("served", "wait_steps", "ride_steps", "trip_cells", "late_rides")
# What the observations read: a state of some copies' rows holds these alone (``FleetState.rows``).
VIEW_ARRAYS = ("t", "n_requests", "released", "n_waiting", "position", "seats", "waiting") + REQUEST_ARRAYS
# the [B] arrays: t, n_requests, released, n_waiting, tallies, detours, abandoned, last_dropoff
_COPY_ARRAYS = 4 + len(TALLIES) + 3
_VEHICLE_ARRAYS = 6  # the [B, N] arrays: position, distance, empty_distance, load, load_steps, returns
_INT = 8  # bytes of one int64 entry


def bytes_per_copy(config: ShuttleConfig, requests: int, view_floats: int | None = None) -> int:
    """What one copy holds: its state at ``requests`` request columns, and one step's observations, masks and
    state() (``view_floats`` floats of observations and state(); the grid's sizes when None)."""
    n, actions = config.n_shuttles, config.n_actions
    per_request = len(REQUEST_ARRAYS) + 2  # and ``due`` and ``waiting``
    state = _INT * (_COPY_ARRAYS + _VEHICLE_ARRAYS * n + n * config.capacity + 2 * n * actions + per_request * requests)
    if view_floats is None:
        view_floats = n * observation_size(config) + state_size(config)
    views = 4 * view_floats + n * actions
    return state + 2 * views  # the observations returned and the final ones of a finished copy


def check_memory(config: ShuttleConfig, copies: int, requests: int, view_floats: int | None = None) -> None:
    validation.within_memory(
        "the fleet core's arrays and one step's observations",
        copies * bytes_per_copy(config, requests, view_floats),
        {"num_envs": copies, "env.n_shuttles": config.n_shuttles, "requests per episode": requests},
    )


@dataclass(frozen=True)
class Places:
    """Where a fleet drives: trips are drawn as cells ``x + width * y`` of a ``width`` x ``height`` grid (a
    network's V nodes as a V x 1 row); each vehicle's ``home`` place and ``start_position`` [N]; ``travel``
    the raveled [V * V] travel times that measure a served trip (None: the grid's Manhattan distance);
    ``view_floats`` the floats of one copy's observations and state() (None: the grid's); ``demand`` a
    ``masp.demand.NodeDemand`` the requests are drawn from (None: the config's, uniform over the places)."""

    width: int
    height: int
    home: np.ndarray
    start_position: np.ndarray
    travel: np.ndarray | None = None
    view_floats: int | None = None
    demand: NodeDemand | None = None

    @property
    def count(self) -> int:
        return self.width * self.height


def grid_places(config: ShuttleConfig) -> Places:
    """The grid's places: each vehicle's start cell as its home, its start cell and heading as its position."""
    w = config.width
    starts = config.shuttle_starts()
    home = np.array([x + w * y for (x, y), _ in starts], np.int64)
    start_position = np.array([(x + w * y) * HEADINGS + h for (x, y), h in starts], np.int64)
    return Places(w, config.height, home, start_position)


def episode_requests(
    config: ShuttleConfig, places: Places, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One copy's episode demand from its own generator, as the per-object env draws it: (request times,
    origins, destinations), from ``places.demand`` where it has one, else the config's times over the places."""
    if places.demand is not None:
        return node_demand_trips(places.demand, config, rng)
    times = request_times(config, rng)
    return (times, *draw_trips(rng, len(times), places.width, places.height))


class FleetState:
    """The arrays of ``copies`` copies of ``config``'s fleet (the table in the module's docstring)."""

    def __init__(self, config: ShuttleConfig, copies: int, places: Places | None = None) -> None:
        n = config.n_shuttles
        self.config = config
        self.places = grid_places(config) if places is None else places
        for name in ("t", "n_requests", "released", "n_waiting"):
            setattr(self, name, np.zeros(copies, np.int64))
        self.tallies = np.zeros((copies, len(TALLIES)), np.int64)  # [B, 5]: added to in one call per step
        for column, name in enumerate(TALLIES):
            setattr(self, name, self.tallies[:, column])
        self.detours = np.zeros(copies, np.float64)
        self.abandoned = np.zeros(copies, np.int64)
        self.last_dropoff = np.full(copies, -1, np.int64)
        self.position = np.zeros((copies, n), np.int64)
        self.distance = np.zeros((copies, n), np.int64)
        self.empty_distance = np.zeros((copies, n), np.int64)
        self.load = np.zeros((copies, n), np.int64)
        self.load_steps = np.zeros((copies, n), np.int64)
        self.returns = np.zeros((copies, n), np.float64)
        self.seats = np.full((copies, n, config.capacity), -1, np.int64)
        for name in ("waiting", *REQUEST_ARRAYS):
            setattr(self, name, np.zeros((copies, 0), np.int64))
        self.due = np.zeros((copies, 0), np.int64)
        self._grow_requests(1)  # one column at least, so that every gather has something to read
        self.targets = np.full((copies, n, config.n_actions), -1, np.int64)
        self.home, self.start_position = self.places.home, self.places.start_position

    @property
    def copies(self) -> int:
        return len(self.t)

    @property
    def request_columns(self) -> int:
        return self.origin.shape[1]

    @property
    def due_span(self) -> int:
        """The keys of one copy in ``due``: the times a request can be due at, and one for never."""
        return self.config.max_cycles + 2

    def rows(self, copies: np.ndarray) -> FleetState:
        """A new state of ``copies``' rows alone (copied, the arrays the observations read), to build their
        views without the others'."""
        part = object.__new__(FleetState)
        part.config, part.places = self.config, self.places
        part.home, part.start_position = self.home, self.start_position
        for name in VIEW_ARRAYS:
            setattr(part, name, getattr(self, name)[copies])
        return part

    def reset(self, copies: np.ndarray, generators: list[np.random.Generator]) -> None:
        """Start a new episode in each of ``copies``, its demand drawn from its own generator, in order."""
        cfg = self.config
        drawn = [episode_requests(cfg, self.places, generator) for generator in generators]
        self._grow_requests(max((len(times) for times, _, _ in drawn), default=0))
        never = cfg.max_cycles + 1
        for b, (times, origins, destinations) in zip(copies, drawn):
            k = len(times)
            self.request_time[b, :k], self.origin[b, :k], self.destination[b, :k] = times, origins, destinations
            self.due[b] = b * self.due_span + never
            self.due[b, :k] += np.minimum(times, never) - never
            self.n_requests[b] = k
        for name in ("released", "n_waiting", "t", "tallies", "abandoned"):
            getattr(self, name)[copies] = 0
        self.last_dropoff[copies] = -1
        self.waiting[copies] = -1
        self.position[copies] = self.start_position
        self.distance[copies] = self.empty_distance[copies] = self.load[copies] = self.load_steps[copies] = 0
        self.returns[copies] = self.detours[copies] = 0.0
        self.seats[copies] = -1

    def _grow_requests(self, columns: int) -> None:
        """At least ``columns`` request columns in every copy (new ones past every copy's requests)."""
        if columns <= self.request_columns:
            return
        check_memory(self.config, self.copies, columns, self.places.view_floats)
        pad = ((0, 0), (0, columns - self.request_columns))
        for name in ("waiting", *REQUEST_ARRAYS):
            setattr(self, name, np.pad(getattr(self, name), pad, constant_values=-1))
        never = np.arange(self.copies)[:, None] * self.due_span + self.config.max_cycles + 1
        self.due = np.concatenate([self.due, np.broadcast_to(never, (self.copies, pad[1][1]))], 1)
