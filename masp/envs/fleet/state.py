"""The state of B independent copies of a stop-action fleet, as arrays with named axes.

Axes: ``B`` copies, ``N`` vehicles, ``S`` seats (the capacity), ``P`` passenger slots, ``A`` actions.
Passenger slot ``p`` of copy ``b`` is that episode's ``p``-th request (by request time, as the per-object
env numbers them); ``P`` is the most requests any copy's episode has had, and slots past a copy's
``n_requests`` are ``EMPTY``. Cells are ``x + width * y``; a position is ``cell * 4 + heading``
(``motion.py``). Times are steps; -1 marks "not yet".

======================  ==========  =========================================================================
array                   axes        what
======================  ==========  =========================================================================
``t``                   [B]         the clock
``n_requests``          [B]         requests of the episode (made or not)
``position``            [B, N]      each vehicle's cell and heading
``distance``            [B, N]      cells driven this episode
``load_steps``          [B, N]      sum over steps of the passengers on board
``returns``             [B, N]      rewards summed this episode
``seats``               [B, N, S]   the passenger slot in each seat, -1 when free (seat order means nothing:
                                    boarding order is (pickup time, slot))
``status``              [B, P]      ``EMPTY``, ``UNRELEASED``, ``WAITING``, ``ONBOARD``, ``SERVED``
``origin``              [B, P]      pickup cell
``destination``         [B, P]      drop-off cell
``request_time``        [B, P]      step the request is made
``pickup_time``         [B, P]      step it boarded, or -1
``dropoff_time``        [B, P]      step it alighted, or -1
``vehicle``             [B, P]      the vehicle it boarded, or -1
``targets``             [B, N, A]   the cell each action drives to now, -1 for none (the action mask is >= 0)
======================  ==========  =========================================================================
"""

from __future__ import annotations

import numpy as np

from masp.core import validation

from ..shuttle.config import ShuttleConfig
from ..shuttle.observation import observation_size, state_size
from .demand import draw_trips, request_times
from .motion import HEADINGS

EMPTY, UNRELEASED, WAITING, ONBOARD, SERVED = range(5)
PASSENGER_ARRAYS = ("origin", "destination", "request_time", "pickup_time", "dropoff_time", "vehicle")
STATE_ARRAYS = ("t", "n_requests", "position", "distance", "load_steps", "returns", "seats", "status", "targets")
_INT = 8  # bytes of one int64 entry


def bytes_per_copy(config: ShuttleConfig, passengers: int) -> int:
    """What one copy holds: its state, one step's observations, masks and state(), at ``passengers`` slots."""
    n, actions = config.n_shuttles, config.n_actions
    state = _INT * (4 * n + n * config.capacity + 2 * n * actions) + (1 + _INT * len(PASSENGER_ARRAYS)) * passengers
    views = 4 * (n * observation_size(config) + state_size(config)) + n * actions
    return state + 2 * views  # the observations returned and the final ones of a finished copy


def check_memory(config: ShuttleConfig, copies: int, passengers: int) -> None:
    validation.within_memory(
        "the fleet core's arrays and one step's observations",
        copies * bytes_per_copy(config, passengers),
        {"num_envs": copies, "env.n_shuttles": config.n_shuttles, "passenger slots": passengers},
    )


class FleetState:
    """The arrays of ``copies`` copies of ``config``'s fleet (the table in the module's docstring)."""

    def __init__(self, config: ShuttleConfig, copies: int) -> None:
        n = config.n_shuttles
        self.config = config
        self.t = np.zeros(copies, np.int64)
        self.n_requests = np.zeros(copies, np.int64)
        self.position = np.zeros((copies, n), np.int64)
        self.distance = np.zeros((copies, n), np.int64)
        self.load_steps = np.zeros((copies, n), np.int64)
        self.returns = np.zeros((copies, n), np.float64)
        self.seats = np.full((copies, n, config.capacity), -1, np.int64)
        self.status = np.zeros((copies, 0), np.int8)
        for name in PASSENGER_ARRAYS:
            setattr(self, name, np.zeros((copies, 0), np.int64))
        self.targets = np.full((copies, n, config.n_actions), -1, np.int64)
        w = config.width
        starts = config.shuttle_starts()
        self.home = np.array([x + w * y for (x, y), _ in starts], np.int64)  # [N] each vehicle's start cell
        self.start_position = np.array([(x + w * y) * HEADINGS + h for (x, y), h in starts], np.int64)

    @property
    def copies(self) -> int:
        return len(self.t)

    @property
    def slots(self) -> int:
        return self.status.shape[1]

    def rows(self, copies: np.ndarray) -> FleetState:
        """A new state of ``copies``' rows alone (copied), to build their views without the others'."""
        part = object.__new__(FleetState)
        part.config, part.home, part.start_position = self.config, self.home, self.start_position
        for name in STATE_ARRAYS + PASSENGER_ARRAYS:
            setattr(part, name, getattr(self, name)[copies])
        return part

    def reset(self, copies: np.ndarray, generators: list[np.random.Generator]) -> None:
        """Start a new episode in each of ``copies``, its demand drawn from its own generator, in order."""
        cfg = self.config
        drawn = []
        for generator in generators:  # each copy's own generator, as the per-object env draws its demand
            times = request_times(cfg, generator)
            drawn.append((times, *draw_trips(generator, len(times), cfg.width, cfg.height)))
        self._grow(max((len(times) for times, _, _ in drawn), default=0))
        for b, (times, origins, destinations) in zip(copies, drawn):
            k = len(times)
            self.status[b] = EMPTY
            self.status[b, :k] = UNRELEASED
            self.request_time[b, :k], self.origin[b, :k], self.destination[b, :k] = times, origins, destinations
            self.n_requests[b] = k
        for name in ("pickup_time", "dropoff_time", "vehicle"):
            getattr(self, name)[copies] = -1
        self.t[copies] = 0
        self.position[copies] = self.start_position
        self.distance[copies] = self.load_steps[copies] = 0
        self.returns[copies] = 0.0
        self.seats[copies] = -1

    def _grow(self, slots: int) -> None:
        """At least ``slots`` passenger slots in every copy (new ones ``EMPTY``)."""
        if slots <= self.slots:
            return
        check_memory(self.config, self.copies, slots)
        pad = ((0, 0), (0, slots - self.slots))
        self.status = np.pad(self.status, pad)
        for name in PASSENGER_ARRAYS:
            setattr(self, name, np.pad(getattr(self, name), pad, constant_values=-1))
