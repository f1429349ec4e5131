"""The PettingZoo face of the array core: ``FleetParallelEnv``, one copy (B = 1) of a stop-action fleet with the
per-object env's API (``shuttle_v0.parallel_env(..., backend="core")``).

>>> from masp.envs import shuttle_v0
>>> env = shuttle_v0.parallel_env(task="fleet_n4", backend="core")
>>> observations, infos = env.reset(seed=0)  # what parallel_env(task="fleet_n4") gives with seed 0
>>> first = observations["shuttle_0"]
>>> first["observation"].shape, first["action_mask"].shape
((69,), (12,))
>>> env.world.shuttles[0].cell, [p.name for p in env.world.waiting]  # the planners' view, built when read
((2, 2), ['P1', 'P2', 'P3', 'P4'])

Given the same seeds and actions it returns what ``ShuttleParallelEnv`` returns (observations, masks, rewards
as Python floats, terminations, truncations, infos with the end-of-episode report and its per-passenger
records, ``state()``, ``action_masks()``, ``stop_targets()``, ``world``) on every config the core covers
(``spec.py``); ``tests/test_fleet_parallel.py`` checks it on whole episodes.

On a road network (``parallel_env(task="fleet_n1000")``, or ``network=`` a ``masp.networks.RoadNetwork``) the
places are node ids: the world's vehicles are ``NetworkVehicle``s (the node each is at or heading to, and the
steps left until it is there), its ``travel`` the network's travel times, so that the planners route by road.

It steps the core's arrays with ``dynamics.step`` itself rather than through ``FleetVectorEnv.step``,
because the batched face restarts a finished copy inside the step that ends it: the final state, which
``state()``, ``world``, ``stop_targets()`` and the report must still show, would be gone, and the next demand
would be drawn at the end of an episode instead of at ``reset()`` (a generator assigned to ``np_random`` in
between would not be used). Driving the arrays directly also skips the [B, N] checks, the final-observation
copies and the batched infos that one copy does not need.

What the arrays do not keep, the face records as it happens (``_Mirror``): when each passenger boarded and
alighted, which vehicle carried it, the drop-off order, and the stop each vehicle drove to. ``world`` is built
from the arrays and that record only when read, at most once a step, with one ``Passenger`` and one ``Shuttle``
(or ``NetworkVehicle``) object per request and vehicle for the whole episode, updated in place (planners keep
``id(p)``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from masp.networks.travel import MANHATTAN, NetworkTravel

from ..shuttle.config import reset_scenario
from ..shuttle.env import DemandSeeding, ShuttleParallelEnv, agent_index, checked_actions
from ..shuttle.guidance import UNRESTRICTED
from ..shuttle.metrics import episode_report
from ..shuttle.types import (
    ABANDONED,
    ONBOARD,
    SERVED,
    UNRELEASED,
    WAITING,
    EpisodeState,
    NetworkVehicle,
    Passenger,
    Shuttle,
)
from . import dynamics
from .motion import HEADINGS
from .state import FleetState
from .vector import FleetVectorEnv

_COPY = np.zeros(1, np.int64)  # the one copy's row, as the core's functions take rows
# A request's status as a small code, so that one comparison finds those that changed since the world was read.
_STATUSES = (UNRELEASED, WAITING, ONBOARD, SERVED, ABANDONED)
_WAITING_CODE, _ONBOARD_CODE, _SERVED_CODE, _ABANDONED_CODE = 1, 2, 3, 4


class _Places:
    """How the core's place numbers read in the world: (x, y) cells on the grid, node ids on a network."""

    def __init__(self, core: FleetVectorEnv) -> None:
        self.width = core.config.width
        self.motion = core._motion
        self.on_network = core.network is not None
        self.travel = NetworkTravel(core.network) if self.on_network else MANHATTAN

    def named(self, places: list[int]) -> list:
        """The world's names of the core's ``places`` (-1: none)."""
        if self.on_network:
            return [p if p >= 0 else None for p in places]
        w = self.width
        return [(p % w, p // w) if p >= 0 else None for p in places]

    def vehicles(self, n: int) -> list[Shuttle] | list[NetworkVehicle]:
        return [NetworkVehicle(i, 0) if self.on_network else Shuttle(i, 0, 0, 0) for i in range(n)]

    def move(self, vehicle: Shuttle | NetworkVehicle, position: int) -> None:
        if self.on_network:
            vehicle.node = int(self.motion.reaches[position])
            vehicle.steps_left = int(self.motion.steps_left[position])
        else:
            cell, vehicle.heading = divmod(position, HEADINGS)
            vehicle.x, vehicle.y = cell % self.width, cell // self.width
            vehicle.guidance = UNRESTRICTED


class _Mirror:
    """One episode's record of what the arrays forget (a passenger's columns are not read after it alights)
    and the ``EpisodeState`` built from both when someone reads it."""

    def __init__(self, state: FleetState, places: _Places) -> None:
        requests = int(state.n_requests[0])
        self.places = places
        self.pickup: list[int | None] = [None] * requests
        self.dropoff: list[int | None] = [None] * requests
        self.carrier: list[int | None] = [None] * requests
        self.served: list[int] = []  # requests in drop-off order
        self.alighted = np.zeros(requests, bool)  # those of them, as a mask
        self.aimed: np.ndarray | None = None  # the place each vehicle's last action drove to (None before a step)
        self.shown = np.zeros(requests, np.int8)  # the status codes of the world last built
        self.world: EpisodeState | None = None  # built on the first read, then updated in place

    def record(self, aimed: np.ndarray, before: np.ndarray, after: np.ndarray, t: int) -> None:
        """One step at clock ``t``: the cells ``aimed`` at [N], the seats ``before`` and ``after`` it [N, S]."""
        self.aimed = aimed
        changed = np.flatnonzero((before != after).any(1))  # most steps nobody boards or alights
        if not len(changed):
            return
        alighted = []
        for vehicle, was, now in zip(changed.tolist(), before[changed].tolist(), after[changed].tolist()):
            was, now = set(was), set(now)
            alighted += [(vehicle, self.pickup[p], p) for p in was - now if p >= 0]
            for p in now - was:
                if p >= 0:
                    self.pickup[p], self.carrier[p] = t, vehicle
        for _, _, p in sorted(alighted):  # as the per-object env: vehicle by vehicle, each in boarding order
            self.dropoff[p] = t
            self.served.append(p)
            self.alighted[p] = True

    def view(self, state: FleetState) -> EpisodeState:
        """The episode's ``EpisodeState`` now (the same object all episode, its records updated in place)."""
        config, places = state.config, self.places
        if self.world is None:
            origins, destinations = (
                places.named(getattr(state, name)[0, : len(self.pickup)].tolist()) for name in ("origin", "destination")
            )
            times = state.request_time[0, : len(self.pickup)].tolist()
            passengers = [
                Passenger(r, o, d, rt, config.max_wait, config.max_ride)
                for r, (o, d, rt) in enumerate(zip(origins, destinations, times))
            ]
            vehicles = places.vehicles(config.n_shuttles)
            self.world = EpisodeState(t=0, passengers=passengers, shuttles=vehicles, travel=places.travel)
        world, passengers = self.world, self.world.passengers
        released, waiting = int(state.released[0]), state.waiting[0, : int(state.n_waiting[0])].tolist()
        seats = state.seats[0]
        codes = np.zeros(len(passengers), np.int8)
        # a request made, neither waiting nor on board, was served, or left unserved (max_wait)
        codes[:released] = np.where(self.alighted[:released], _SERVED_CODE, _ABANDONED_CODE)
        codes[waiting] = _WAITING_CODE
        codes[seats[seats >= 0]] = _ONBOARD_CODE
        changed = np.flatnonzero(codes != self.shown)
        for r, code in zip(changed.tolist(), codes[changed].tolist()):
            p = passengers[r]
            p.status, p.pickup_time, p.dropoff_time = _STATUSES[code], self.pickup[r], self.dropoff[r]
            p.shuttle = self.carrier[r]
        self.shown = codes
        world.t, world.next_release = int(state.t[0]), released
        world.waiting = [passengers[r] for r in waiting]
        world.served = [passengers[r] for r in self.served]
        self._place_vehicles(state)
        return world

    def _place_vehicles(self, state: FleetState) -> None:
        passengers = self.world.passengers
        rows = zip(
            self.world.shuttles,
            state.position[0].tolist(),
            state.seats[0].tolist(),
            state.distance[0].tolist(),
            state.empty_distance[0].tolist(),
            state.load_steps[0].tolist(),
        )
        aimed = None if self.aimed is None else self.places.named(self.aimed.tolist())
        for i, (vehicle, position, seats, distance, empty_distance, load_steps) in enumerate(rows):
            self.places.move(vehicle, position)
            riders = sorted((self.pickup[p], p) for p in seats if p >= 0)  # boarding order
            vehicle.onboard = [passengers[p] for _, p in riders]
            vehicle.distance, vehicle.empty_distance, vehicle.load_steps = distance, empty_distance, load_steps
            if aimed is not None:
                vehicle.target = aimed[i]


class FleetParallelEnv(DemandSeeding, ParallelEnv):
    """``ShuttleParallelEnv``'s API on one copy of the array core, for the configs ``spec.core_config`` covers
    (others are refused in one line naming each option). ``reset(options={"scenario": ...})`` is refused: the
    core draws its demand."""

    metadata = ShuttleParallelEnv.metadata

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        self._core = core = FleetVectorEnv(num_envs=1, render_mode=render_mode, **kwargs)
        self.config = config = core.config
        self.network = core.network
        self._places = _Places(core)
        self.render_mode = render_mode
        self.possible_agents = self._core.possible_agents
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        self._agent_set = set(self.possible_agents)
        self.agents: list[str] = []
        self.state_space = self._core.state_space
        # The core's spaces hold the mask; without action_masks an agent observes the array alone.
        space = core.single_observation_space if config.action_masks else core.single_observation_space["observation"]
        self._observation_spaces = [space for _ in self.possible_agents]
        self._action_spaces = [spaces.Discrete(config.n_actions) for _ in self.possible_agents]
        self._np_random: np.random.Generator | None = None
        self._np_random_seed: int | None = None
        self._views: dict[str, np.ndarray] | None = None  # the core's observations and masks, [1, N, ...]
        self._mirror: _Mirror | None = None
        self._world_is_now = False  # whether the mirror's world shows the present step

    # -- spaces: built once, so every call returns the same object ------------------------------
    def observation_space(self, agent: str) -> spaces.Space:
        return self._observation_spaces[agent_index(self._index, agent, self.possible_agents)]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._action_spaces[agent_index(self._index, agent, self.possible_agents)]

    # -- episode -------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        if reset_scenario(seed, options) is not None:
            raise ValueError(
                "reset options['scenario'] is not covered by the array fleet core (it draws its demand); "
                "use shuttle_v0.parallel_env(backend='objects')"
            )
        if seed is not None:
            self._seed(seed)
        state = self._core._state
        self._core._generators = [self.np_random]  # the copy's demand from this env's own generator
        self._core._start(_COPY)
        self._views = self._core._observe(state)
        self._mirror = _Mirror(state, self._places)
        self._world_is_now = False
        self.agents = self.possible_agents[:]
        return self._observations(), {agent: {} for agent in self.agents}

    def step(self, actions: dict):
        if self._views is None or not self.agents:
            raise RuntimeError("step() called on a finished episode (or before reset()); call reset() first")
        cfg, state, agents = self.config, self._core._state, self.agents
        chosen = np.array(checked_actions(actions, agents, self._agent_set, cfg.n_actions), np.int64)
        aimed = dynamics.aimed(state, self._core._motion, chosen[None])
        seats = state.seats[0].copy()
        done, out_of_time, rewards = dynamics.step(state, cfg, self._core._motion, aimed)
        t, terminated, truncated = int(state.t[0]), bool(done[0]), bool(out_of_time[0])
        self._views = self._core._observe(state)
        self._mirror.record(aimed[0], seats, state.seats[0], t)
        self._world_is_now = False
        if terminated or truncated:
            report = episode_report(self.world)
            returns = state.returns[0].tolist()
            # "r" and "l" follow the Gymnasium/SB3 episode-statistics convention, as the per-object env's.
            infos = {a: {"episode": {"r": returns[i], "l": t, **report}} for i, a in enumerate(agents)}
            self.agents = []
        else:
            infos = {a: {} for a in agents}
        return (
            self._observations(),
            dict(zip(agents, rewards[0].tolist())),
            dict.fromkeys(agents, terminated),
            dict.fromkeys(agents, truncated),
            infos,
        )

    # -- views ---------------------------------------------------------------------------------
    def _observations(self) -> dict:
        """Each agent's rows of this step's arrays (new arrays every step, so the rows are never overwritten)."""
        rows = self._views["observation"][0]
        if self.config.action_masks:
            masks = self._views["action_mask"][0]
            return {a: {"observation": o, "action_mask": m} for a, o, m in zip(self.possible_agents, rows, masks)}
        return dict(zip(self.possible_agents, rows))

    def state(self) -> np.ndarray:
        if self._views is None:
            raise RuntimeError("state() called before reset()")
        return self._core._global_state()[0]

    def action_masks(self) -> dict[str, np.ndarray]:
        """The current action mask of every shuttle (also in the observation with action_masks=True)."""
        if self._views is None:
            raise RuntimeError("action_masks() called before reset()")
        return dict(zip(self.possible_agents, self._views["action_mask"][0].copy()))

    def stop_targets(self, agent: str) -> list:
        """The place each of ``agent``'s actions drives to now (a cell, or a network's node; None: nothing there)."""
        if self._views is None:
            raise RuntimeError("stop_targets() called before reset()")
        places = self._core._state.targets[0, agent_index(self._index, agent, self.possible_agents)].tolist()
        return self._places.named(places)

    @property
    def world(self) -> EpisodeState:
        """The current episode's state (read it; do not modify it), built from the arrays when read: read it
        through ``env.world`` each step, as its fields are brought up to date then."""
        if self._mirror is None:
            raise RuntimeError("no episode yet: call reset() first")
        if not self._world_is_now:
            self._mirror.view(self._core._state)
            self._world_is_now = True
        return self._mirror.world

    def render(self) -> None:
        """Nothing: the core renders nothing (a ``render_mode`` is refused at construction)."""
        return None

    def close(self) -> None:
        """Nothing to release (the face holds arrays only)."""
