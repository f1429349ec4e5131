"""The PettingZoo parallel environment that ties the shuttle world's parts together."""

from __future__ import annotations

import operator
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import dynamics, observation
from .config import ShuttleConfig, build_config, reset_scenario
from .demand import generate_demand, parse_scenario
from .metrics import episode_report
from .reward import step_rewards
from .steering import steer
from .types import EpisodeState, Guidance, Shuttle
from .viewer import installed_render_modes


class DemandSeeding:
    """``np_random`` and ``np_random_seed`` as Gymnasium and PettingZoo envs have them, for an env that draws its
    demand from ``np_random`` (this env and the array core's PettingZoo face); the env sets ``_np_random`` and
    ``_np_random_seed`` to None at construction."""

    _np_random: np.random.Generator | None
    _np_random_seed: int | None

    @property
    def np_random(self) -> np.random.Generator:
        """The generator the demand is drawn from: ``reset(seed=s)`` makes it ``np.random.default_rng(s)``, and
        a reset without a seed draws on from it. Before any seed it starts from fresh entropy."""
        self._start_np_random()
        return self._np_random

    @np_random.setter
    def np_random(self, generator: np.random.Generator) -> None:
        self._np_random, self._np_random_seed = generator, -1  # a given generator's seed is unknown (Gymnasium's -1)

    @property
    def np_random_seed(self) -> int:
        """The seed ``np_random`` was made from (the entropy drawn if no reset had a seed; -1 if a generator
        was assigned), as Gymnasium's ``Env.np_random_seed``."""
        self._start_np_random()
        return self._np_random_seed

    def _start_np_random(self) -> None:
        if self._np_random is None:  # no seed yet: fresh entropy, kept so that np_random_seed replays it
            self._seed(int(np.random.SeedSequence().entropy))

    def _seed(self, seed: int) -> None:
        self._np_random, self._np_random_seed = np.random.default_rng(seed), int(seed)


def agent_index(index: dict[str, int], agent: str, possible_agents: list[str]) -> int:
    """``agent``'s position in ``possible_agents`` (``index`` maps them), or a one-line ValueError."""
    try:
        return index[agent]
    except (KeyError, TypeError):
        raise ValueError(f"unknown agent {agent!r}; agents are {possible_agents}") from None


def checked_actions(actions: Any, agents: list[str], agent_set: set[str], n_actions: int) -> list[int]:
    """The action of each of ``agents`` in order from ``actions`` ({agent: integer in [0, n_actions)}), or a
    one-line ValueError naming what is wrong."""
    if not isinstance(actions, dict):
        raise ValueError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
    if len(actions) != len(agents) or actions.keys() != agent_set:
        unknown = sorted(map(str, set(actions) - set(agents)))
        missing = sorted(set(agents) - set(actions))
        raise ValueError(
            "bad action dict:"
            + (f" unknown agent(s) {unknown};" if unknown else "")
            + (f" missing action for {missing};" if missing else "")
        )
    chosen = []
    for agent in agents:
        value = actions[agent]
        if type(value) is int and 0 <= value < n_actions:  # the common case, checked cheaply
            chosen.append(value)
            continue
        try:
            action = operator.index(value)
        except TypeError:
            raise ValueError(f"action for {agent} must be an integer in [0, {n_actions}), got {value!r}") from None
        if not 0 <= action < n_actions:
            raise ValueError(f"action for {agent} must be in [0, {n_actions}), got {action}")
        chosen.append(action)
    return chosen


class ShuttleParallelEnv(DemandSeeding, ParallelEnv):
    """N shuttles serving ride requests on a grid; with ``preset="paper", faithful=True`` and one
    shuttle it is, step for step, the environment published with the preprint.

    Keyword arguments are the fields of :class:`ShuttleConfig` plus ``task`` (a named benchmark task,
    ``tasks.TASKS``), ``preset``, ``faithful`` and the names of single :class:`Quirks`.
    ``reset(options={"scenario": [...]})`` plays one episode on explicit requests instead of the
    configured demand.
    """

    metadata = {
        "name": "shuttle_v0",
        "render_modes": installed_render_modes(),  # "ansi"; "human" and "rgb_array" with the render extra
        "render_fps": 4,
        "is_parallelizable": True,
    }

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        self.config: ShuttleConfig = build_config(render_mode=render_mode, **kwargs)
        if self.config.demand == "scenario":
            parse_scenario(self.config.scenario, self.config)  # fail at construction, not at reset
        if render_mode is not None:
            from .viewer import require_render_packages  # fail now, not at the first render()

            require_render_packages(render_mode, f"render_mode={render_mode!r}")
        self.render_mode = render_mode
        self.possible_agents = [f"shuttle_{i}" for i in range(self.config.n_shuttles)]
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self.state_space = observation.state_space(self.config)
        self._observation_spaces = [observation.observation_space(self.config) for _ in self.possible_agents]
        self._action_spaces = [spaces.Discrete(self.config.n_actions) for _ in self.possible_agents]
        self._np_random: np.random.Generator | None = None
        self._np_random_seed: int | None = None
        self._state: EpisodeState | None = None
        self._returns = [0.0] * self.config.n_shuttles
        self._viewer = None
        self._last_guidance: list[Guidance] | None = None  # survives reset() in faithful mode
        self._agent_set: set[str] = set()
        self._any_max_wait = False
        self._stop_targets: list[list] | None = None  # action_mode="stop": each action's cell, per shuttle

    # -- spaces: built once, so every call returns the same object ------------------------------
    def observation_space(self, agent: str) -> spaces.Space:
        return self._observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._action_spaces[self._check_agent(agent)]

    def _check_agent(self, agent: str) -> int:
        return agent_index(self._index, agent, self.possible_agents)

    # -- episode -------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        cfg = self.config
        scenario = reset_scenario(seed, options)
        if seed is not None:
            self._seed(seed)
        passengers = parse_scenario(scenario, cfg) if scenario is not None else generate_demand(cfg, self.np_random)
        shuttles = [Shuttle(i, cell[0], cell[1], heading) for i, (cell, heading) in enumerate(cfg.shuttle_starts())]
        self._state = state = EpisodeState(t=0, passengers=passengers, shuttles=shuttles)
        dynamics.release(state, cfg)
        if cfg.quirks.stale_guidance_after_reset and cfg.guidance == "paper":
            # The published env never clears its blocked set: the first move of an episode is
            # tested against the cells computed at the previous episode's last step.
            if self._last_guidance is not None:
                for shuttle, guidance in zip(shuttles, self._last_guidance):
                    shuttle.guidance = guidance
        else:
            dynamics.update_guidance(state, cfg, now=0)
        self.agents = self.possible_agents[:]
        self._agent_set = set(self.agents)
        self._any_max_wait = any(p.max_wait is not None for p in passengers)
        self._returns = [0.0] * cfg.n_shuttles
        return self._observations(), {agent: {} for agent in self.agents}

    def step(self, actions: dict):
        state, cfg = self._state, self.config
        if state is None or not self.agents:
            raise RuntimeError("step() called on a finished episode (or before reset()); call reset() first")
        chosen = checked_actions(actions, self.agents, self._agent_set, cfg.n_actions)
        if cfg.action_mode == "stop":
            for shuttle, targets, action in zip(state.shuttles, self._stop_targets, chosen):
                shuttle.target = targets[action] or shuttle.cell
            chosen = [steer(shuttle, shuttle.target, cfg) for shuttle in state.shuttles]
        state.t += 1
        width, height = cfg.grid_size
        for shuttle, action in zip(state.shuttles, chosen):
            dynamics.move(shuttle, action, width, height)
        stale = cfg.quirks.guidance_from_previous_step
        if stale:
            dynamics.update_guidance(state, cfg, now=state.t - 1)
        boarded, alighted = dynamics.serve(state, cfg)
        if self._any_max_wait:
            dynamics.abandon(state)
        if state.next_release < len(state.passengers):
            dynamics.release(state, cfg)
        if not stale:
            dynamics.update_guidance(state, cfg, now=state.t)

        out_of_time = state.t >= cfg.max_cycles
        if cfg.quirks.terminate_when_current_served:
            done = dynamics.nobody_left(state)
        else:
            done = dynamics.all_released(state) and dynamics.nobody_left(state)
        if cfg.quirks.time_limit_as_termination:
            terminated, truncated = done or out_of_time, False
        else:
            terminated, truncated = done, out_of_time and not done
        rewards = step_rewards(state, cfg, boarded, alighted, episode_over=terminated)

        agents = self.agents
        for i, r in enumerate(rewards):
            self._returns[i] += r
        obs = self._observations()
        if terminated or truncated:
            self._last_guidance = [s.guidance for s in state.shuttles]
            report = episode_report(state)
            # "r" and "l" follow the Gymnasium/SB3 episode-statistics convention, which SB3 logs.
            infos = {a: {"episode": {"r": self._returns[i], "l": state.t, **report}} for i, a in enumerate(agents)}
            self.agents = []
        else:
            infos = {a: {} for a in agents}
        if self.render_mode == "human":
            self.render()
        return (
            obs,
            dict(zip(agents, rewards)),
            dict.fromkeys(agents, terminated),
            dict.fromkeys(agents, truncated),
            infos,
        )

    # -- views ---------------------------------------------------------------------------------
    def _observations(self) -> dict:
        state, cfg = self._state, self.config
        if cfg.observation == "paper":
            # Fresh guidance has just chosen the same targets the observation names: reuse them.
            reuse = cfg.guidance == "paper" and not cfg.quirks.guidance_from_previous_step
            arrays = [
                np.array(
                    observation.paper_observation(
                        s, state, cfg, (s.guidance.pickup_target, s.guidance.dropoff_target) if reuse else None
                    ),
                    np.float32,
                )
                for s in state.shuttles
            ]
        else:
            listed = observation.listed_waiting(state, cfg)
            arrays = list(observation.full_observations(state, cfg, listed))
            if cfg.action_mode == "stop":
                self._stop_targets = observation.stop_targets(state, cfg, listed)
        if cfg.action_masks:
            return {
                agent: {"observation": arr, "action_mask": mask}
                for agent, arr, mask in zip(self.possible_agents, arrays, self._masks())
            }
        return dict(zip(self.possible_agents, arrays))

    def _masks(self) -> list[np.ndarray]:
        if self.config.action_mode == "stop":
            return [np.array([cell is not None for cell in targets], np.int8) for targets in self._stop_targets]
        return [observation.action_mask(s, self.config) for s in self._state.shuttles]

    def state(self) -> np.ndarray:
        if self._state is None:
            raise RuntimeError("state() called before reset()")
        return observation.global_state(self._state, self.config)

    def action_masks(self) -> dict[str, np.ndarray]:
        """The current action mask of every shuttle (also in the observation with action_masks=True)."""
        if self._state is None:
            raise RuntimeError("action_masks() called before reset()")
        return dict(zip(self.possible_agents, self._masks()))

    def stop_targets(self, agent: str) -> list:
        """``action_mode="stop"``: the cell each of ``agent``'s actions drives to now (None: nothing there)."""
        if self.config.action_mode != "stop":
            raise RuntimeError("stop_targets() needs action_mode='stop'")
        if self._state is None:
            raise RuntimeError("stop_targets() called before reset()")
        return list(self._stop_targets[self._check_agent(agent)])

    @property
    def world(self) -> EpisodeState:
        """The current episode's state (read it; do not modify it)."""
        if self._state is None:
            raise RuntimeError("no episode yet: call reset() first")
        return self._state

    def render(self):
        if self.render_mode is None:
            return None
        if self._state is None:
            raise RuntimeError("render() called before reset()")
        from .viewer import Viewer  # matplotlib only when someone renders

        if self._viewer is None:
            self._viewer = Viewer(self.config)
        return self._viewer.render(self._state, self.render_mode)

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
