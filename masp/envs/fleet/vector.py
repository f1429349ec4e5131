"""The batched face: B copies of a stop-action fleet stepped as arrays, ``shuttle_v0.vector_env``.

>>> from masp.envs import shuttle_v0
>>> envs = shuttle_v0.vector_env(task="fleet_n4", num_envs=8)
>>> observations, infos = envs.reset(seed=0)  # copy b plays what parallel_env(task="fleet_n4") plays with seed b
>>> observations["observation"].shape, observations["action_mask"].shape
((8, 4, 69), (8, 4, 12))
>>> actions = observations["action_mask"].argmax(-1)  # [B, N]: each vehicle's first allowed action
>>> observations, rewards, terminations, truncations, infos = envs.step(actions)
>>> rewards.shape, infos["ended"].size
((8, 4), 0)

A copy whose episode ends resets itself in the same step, drawing its next demand from its own generator
as ``parallel_env`` does on a reset without a seed: the observation returned for it is its new episode's
first; ``infos`` names the copies that ended (``ended`` [E]), and holds their episodes (``episode``: one
dict per ended copy with ``r`` [N], ``l`` and ``metrics``, those of ``parallel_env``'s
``infos[agent]["episode"]``) and their last observations (``final_observation``, arrays [E, N, ...]).

With ``autoreset=False`` a copy whose episode ends keeps its final state: the step returns its last
observation (and ``state()`` its final state), the infos are the same, and the copy waits for
``reset(copies=...)``, which restarts the copies named (a [B] bool mask or their indices) and leaves the
others' episodes as they are; stepping a copy that ended and was not restarted is refused. The TorchRL face
(``masp.envs.torchrl``) plays it so.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from gymnasium import spaces

from masp.core import validation
from masp.core.validation import Limit
from masp.demand import NodeDemand
from masp.networks import RoadNetwork

from ..shuttle import observation as shuttle_observation
from ..shuttle.config import MAX_EXPECTED_POISSON_REQUESTS
from ..shuttle.tasks import on_network
from . import dynamics, network_observation, observation
from .metrics import episode_metrics
from .motion import HEADINGS, grid_motion
from .network_motion import network_motion
from .spec import core_config, task_demand, task_network, task_others_observed
from .state import FleetState, Places, check_memory

MAX_COPIES = Limit(1_048_576, "env copies one vector env steps")


class FleetVectorEnv:
    """``num_envs`` copies of the stop-action fleet that ``core_config(task, **options)`` describes, on the
    grid, or on ``network`` (a ``masp.networks.RoadNetwork``; a network task such as ``"fleet_n1000"``
    brings its own) with its vehicles at ``start_nodes`` (default: vehicle ``i`` at node ``(i * V) // N``),
    each observing its ``others_observed`` nearest other vehicles (default: the task's, all N - 1 but for
    ``"fleet_n1000"``'s 16), its requests drawn from ``node_demand`` (a ``masp.demand.NodeDemand`` over the
    ``poisson_horizon`` steps from step 1 on, in place of the config's Poisson requests uniform over the nodes)."""

    # the step and the views on the grid, as modules of the same functions (``torch_core`` has its own)
    _dynamics = dynamics
    _observation = observation

    def __init__(
        self,
        task: str | None = None,
        num_envs: int = 1,
        network: RoadNetwork | None = None,
        start_nodes: Any = None,
        others_observed: int | None = None,
        autoreset: bool = True,
        node_demand: NodeDemand | None = None,
        **options: Any,
    ) -> None:
        validation.integer("num_envs", num_envs, 1, MAX_COPIES)
        validation.flag("autoreset", autoreset)
        self.autoreset = autoreset
        if network is None and on_network(task):
            network = task_network(task)
            node_demand = task_demand(task) if node_demand is None else node_demand
        self.network = network
        self.num_envs = num_envs
        if network is None:
            if start_nodes is not None:
                raise ValueError("start_nodes needs a network (on the grid, start_cells places the vehicles)")
            if others_observed is not None:
                raise ValueError("others_observed needs a network (the grid core observes every other vehicle)")
            if node_demand is not None:
                raise ValueError("node_demand needs a network (on the grid the config's demand is drawn)")
            self.others_observed = None
            self.config = config = core_config(task=task, **options)
            check_memory(config, num_envs, max(1, config.initial_requests))
            self.single_observation_space = shuttle_observation.observation_space(
                dataclasses.replace(config, action_masks=True)
            )
            self.state_space = shuttle_observation.state_space(config)
            self._motion = grid_motion(config.width, config.height)
            places = None
        else:
            if not isinstance(network, RoadNetwork):
                validation.fail("network", "a masp.networks.RoadNetwork", type(network).__name__)
            self.config = config = core_config(task=task, on_network=True, **options)
            starts = self._start_nodes(start_nodes)
            if others_observed is None:
                others_observed = task_others_observed(task)
            network_observation.check_others_observed(config, others_observed)
            self.others_observed = others_observed
            floats = config.n_shuttles * network_observation.observation_size(config, others_observed)
            floats += network_observation.state_size(config)
            check_memory(config, num_envs, max(1, config.initial_requests), floats)
            self.single_observation_space = network_observation.observation_space(config, others_observed)
            self.state_space = network_observation.state_space(config)
            self._motion = network_motion(network)  # the tables: made last, once everything is checked
            demand = self._checked_demand(node_demand, options)
            places = Places(network.num_nodes, 1, starts, starts, self._motion.travel, floats, demand)
        self.possible_agents = [f"shuttle_{i}" for i in range(config.n_shuttles)]
        self.single_action_space = spaces.Discrete(config.n_actions)
        self._state = self._new_state(config, num_envs, places)
        self._generators: list[np.random.Generator] | None = None
        self._observations: dict[str, np.ndarray] | None = None
        self._ended = np.zeros(num_envs, bool)  # without autoreset: the copies that ended and wait for a reset
        # the views of the last full observation: the arrays every step changes and every reset calls _start
        self._views: observation.Views | network_observation.NetworkViews | None = None

    @staticmethod
    def _new_state(config, copies: int, places: Places | None) -> FleetState:
        return FleetState(config, copies, places)

    def _checked_demand(self, demand: NodeDemand | None, options: dict) -> NodeDemand | None:
        """``demand`` if it can draw this network's requests: a weight per node, an expected count within the
        Poisson demand's bound over ``poisson_horizon`` steps, and no Poisson options beside it."""
        if demand is None:
            return None
        if not isinstance(demand, NodeDemand):
            validation.fail("node_demand", "a masp.demand.NodeDemand", type(demand).__name__)
        if len(demand.weights) != self.network.num_nodes:
            validation.fail(
                "node_demand", f"weights for the network's {self.network.num_nodes} nodes", len(demand.weights)
            )
        given = [name for name in ("poisson_rate", "initial_requests") if name in options]
        if given:
            raise ValueError(
                f"node_demand draws the requests: leave out {', '.join(given)} (its rate and profile set them)"
            )
        expected = float(demand.rates(self.config.poisson_horizon).sum())
        if expected > MAX_EXPECTED_POISSON_REQUESTS:
            raise ValueError(
                f"node_demand expects {expected:.0f} requests over poisson_horizon={self.config.poisson_horizon} "
                f"steps, more than masp's limit of {MAX_EXPECTED_POISSON_REQUESTS} an episode"
            )
        return demand

    def _start_nodes(self, start_nodes: Any) -> np.ndarray:
        """[N] each vehicle's start node: ``start_nodes`` checked, or vehicle ``i`` at ``(i * V) // N``."""
        network, n = self.network, self.config.n_shuttles
        if start_nodes is None:
            return np.arange(n, dtype=np.int64) * network.num_nodes // n  # spread over the node numbers
        starts = network.check_nodes(start_nodes, "start_nodes").astype(np.int64)
        if starts.shape != (n,):
            validation.fail("start_nodes", f"one node per vehicle ({n})", list(np.asarray(start_nodes).shape))
        return starts

    def vehicle_nodes(self) -> np.ndarray:
        """[B, N] the node each vehicle is at: on a network -1 inside an edge; on the grid its cell."""
        if self.network is None:
            return self._state.position // HEADINGS
        return self._motion.node_at.take(self._state.position)

    # -- episode -------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None, copies: Any = None):
        """Every copy starts an episode, or with ``copies`` (a [B] bool mask or copy indices) those copies only,
        the others keeping theirs; with ``seed``, copy b's demand generator is ``default_rng(seed + b)`` (of the
        copies restarted). The observations of every copy (new arrays), and ``{}``."""
        validation.integer("seed", seed, 0, optional=True)
        if options is not None:
            raise ValueError(f"vector_env reset takes no options (scenarios are not covered), got {options!r}")
        if copies is not None:
            return self._reset_copies(self._checked_copies(copies), seed), {}
        copies = np.arange(self.num_envs)
        if seed is not None:
            self._generators = [np.random.default_rng(seed + b) for b in copies]
        elif self._generators is None:
            self._generators = [np.random.default_rng() for _ in copies]
        self._start(copies)
        self._observations = self._observe(self._state)
        return self._observations, {}

    def _reset_copies(self, copies: np.ndarray, seed: int | None) -> dict[str, np.ndarray]:
        if self._observations is None:
            raise RuntimeError("reset(copies=...) called before reset(); call reset() first")
        if seed is not None:
            for b in copies.tolist():
                self._generators[b] = np.random.default_rng(seed + b)
        observations = {name: self._copied(value) for name, value in self._observations.items()}
        if len(copies):
            self._start(copies)
            for name, value in self._observe(self._state.rows(copies), copies).items():
                observations[name][copies] = value
        self._observations = observations
        return observations

    def _checked_copies(self, copies: Any) -> np.ndarray:
        """The sorted indices of ``copies``: a [B] bool mask, or distinct indices in [0, B)."""
        array, b = np.asarray(copies), self.num_envs
        if array.dtype == bool:
            if array.shape != (b,):
                validation.fail("copies", f"a bool mask of shape ({b},)", array.shape)
            return np.flatnonzero(array)
        if array.ndim != 1 or not (np.issubdtype(array.dtype, np.integer) or array.size == 0):
            validation.fail("copies", "a [B] bool mask or a list of copy indices", array.tolist())
        array = np.unique(array.astype(np.int64))
        if len(array) and (array[0] < 0 or array[-1] >= b):
            validation.fail("copies", f"indices in [0, {b})", array.tolist())
        return array

    def step(self, actions: Any):
        if self._observations is None:
            raise RuntimeError("step() called before reset(); call reset() first")
        actions = self._checked(actions)
        if self._ended.any():  # only without autoreset
            raise RuntimeError(
                f"copies {np.flatnonzero(self._ended).tolist()} ended: reset(copies=...) them before stepping"
            )
        done, truncated, rewards = self._advance(actions)
        observations = self._observe(self._state)
        ended = self._indices(done | truncated)
        infos = {"ended": ended, "episode": (), "final_observation": {k: v[ended] for k, v in observations.items()}}
        if len(ended):
            infos["episode"] = self._episodes(ended)
        if len(ended) and not self.autoreset:
            self._ended[ended] = True
        elif len(ended):
            self._start(ended)
            for name, value in self._observe(self._state.rows(ended), ended).items():
                observations[name][ended] = value
        self._observations = observations
        return observations, rewards, self._per_vehicle(done), self._per_vehicle(truncated), infos

    def state(self) -> np.ndarray:
        """[B, state_size] every copy's centralized state (``parallel_env``'s ``state()``)."""
        if self._observations is None:
            raise RuntimeError("state() called before reset()")
        return self._global_state()

    def _global_state(self) -> np.ndarray:
        views = self._views if self._views is not None else self._views_of(self._state)
        if self.network is not None:
            return network_observation.global_state(self._state, self.config, views)
        return self._observation.global_state(self._state, self.config, views)

    def close(self) -> None:
        """Nothing to release (the face holds arrays only); there for the vector-env protocol."""

    # -- internals: the array library's part (``torch_core.vector`` plays them on tensors) -------------
    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of every copy: ``(done, truncated, rewards)``."""
        state = self._state
        return dynamics.step(state, self.config, self._motion, dynamics.aimed(state, self._motion, actions))

    def _episodes(self, ended: np.ndarray) -> tuple[dict, ...]:
        """The episode records of the copies ``ended`` (``parallel_env``'s ``infos[agent]["episode"]``)."""
        rows, index = self._finished_rows(ended)
        metrics = episode_metrics(rows, self.config, index)
        return tuple({"r": rows.returns[i].copy(), "l": int(rows.t[i]), "metrics": m} for i, m in zip(index, metrics))

    def _finished_rows(self, ended: np.ndarray) -> tuple[Any, np.ndarray]:
        """What ``episode_metrics`` reads of the copies ``ended``, and their rows in it."""
        return self._state, ended

    @staticmethod
    def _mask(targets: np.ndarray) -> np.ndarray:
        return (targets >= 0).astype(np.int8)

    @staticmethod
    def _indices(mask: np.ndarray) -> np.ndarray:
        return np.flatnonzero(mask)

    @staticmethod
    def _copied(value: np.ndarray) -> np.ndarray:
        return value.copy()

    def _per_vehicle(self, value: np.ndarray) -> np.ndarray:
        """[B] -> [B, N]: a copy's vehicles end together."""
        return np.repeat(value[:, None], self.config.n_shuttles, 1)

    def _start(self, copies: np.ndarray) -> None:
        self._state.reset(copies, [self._generators[b] for b in copies])
        self._ended[copies] = False
        self._views = None
        self._dynamics.release(self._state)

    def _views_of(self, state: FleetState) -> observation.Views | network_observation.NetworkViews:
        if self.network is None:
            return self._observation.Views(state, self.config)
        return network_observation.NetworkViews(state, self.config, self._motion)

    def _observe(self, state: FleetState, copies: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The observations and masks of ``state``'s copies; their stop targets stored for the next step, and
        with every copy observed its views, which ``state()`` reads until the arrays next change."""
        views = self._views_of(state)
        if self.network is None:
            targets = self._observation.stop_targets(state, self.config, views)
            seen = self._observation.full_observations(state, self.config, views)
        else:
            targets = network_observation.stop_targets(state, self.config, views)
            seen = network_observation.observations(state, self.config, views, self.others_observed)
        if copies is None:
            self._state.targets, self._views = targets, views
        else:
            self._state.targets[copies] = targets
        return {"observation": seen, "action_mask": self._mask(targets)}

    def _checked(self, actions: Any) -> np.ndarray:
        array = np.asarray(actions)
        shape, n = (self.num_envs, self.config.n_shuttles), self.config.n_actions
        if array.shape != shape or not (np.issubdtype(array.dtype, np.integer) or array.size == 0):
            raise ValueError(f"actions must be integers of shape {shape}, got {array.dtype} of shape {array.shape}")
        if array.size and (array.min() < 0 or array.max() >= n):
            raise ValueError(f"actions must be in [0, {n}), got values from {array.min()} to {array.max()}")
        return array.astype(np.int64, copy=False)
