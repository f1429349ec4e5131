"""The environment contract, and the env copies the trainer steps.

The contract (what the trainer checks and relies on):
  * a zero-argument factory ``env_fn()`` returns a PettingZoo ``ParallelEnv``;
  * agents are ``possible_agents`` for the whole episode, and all end together (terminations or
    truncations, never a mix);
  * every agent has the same Discrete action space and a Box observation of the same size, or a dict
    ``{"observation": Box, "action_mask": MultiBinary | Box of 0/1}`` when action masks are on;
  * ``env.state()`` / ``env.state_space`` give the global state for the critic;
  * ``infos[agent]["episode"]["metrics"]`` may carry numeric episode metrics; they are logged.

``inspect_env`` checks an env against it once and reads its sizes into an ``EnvSpec``;
``read_observations`` turns one step's observations into arrays, checking them. ``SyncParallelVecEnv``
steps a batch of copies in this process, ``SubprocParallelVecEnv`` splits them over worker processes;
both auto-reset and give identical results.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import traceback
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import cloudpickle
import numpy as np
import torch
from gymnasium import spaces

EnvFn = Callable[[], Any]


@dataclass(frozen=True)
class EnvSpec:
    """What the trainer needs to know about an environment, read once from its spaces."""

    agents: tuple[str, ...]
    obs_dim: int
    n_actions: int
    state_dim: int
    has_action_mask: bool

    @property
    def n_agents(self) -> int:
        return len(self.agents)


def inspect_env(env: Any) -> EnvSpec:
    """Check that ``env`` fits MAPPO's contract and read its sizes. Raises ValueError otherwise."""
    agents = tuple(env.possible_agents)
    if not agents:
        raise ValueError("environment has zero agents (possible_agents is empty)")

    action_spaces = {a: env.action_space(a) for a in agents}
    for agent, space in action_spaces.items():
        if not isinstance(space, spaces.Discrete):
            # ValueError, not TypeError, for every unsupported env: callers handle one exception type.
            raise ValueError(f"MAPPO needs Discrete action spaces; agent {agent!r} has {space}")
    if len({space.n for space in action_spaces.values()}) > 1:
        detail = ", ".join(f"{a}: {s}" for a, s in action_spaces.items())
        raise ValueError(f"heterogeneous action spaces: the shared actor needs one action set ({detail})")
    n_actions = int(action_spaces[agents[0]].n)

    obs_dims, masked = {}, {}
    for agent in agents:
        space = env.observation_space(agent)
        masked[agent] = isinstance(space, spaces.Dict)
        if masked[agent]:
            if set(space.spaces) != {"observation", "action_mask"}:
                raise ValueError(
                    f"agent {agent!r}: dict observations must have exactly the keys "
                    f"'observation' and 'action_mask', got {sorted(space.spaces)}"
                )
            mask_space = space["action_mask"]
            if (
                not isinstance(mask_space, (spaces.MultiBinary, spaces.Box))
                or int(np.prod(mask_space.shape)) != n_actions
            ):
                raise ValueError(
                    f"agent {agent!r}: action_mask space {mask_space} must be MultiBinary or "
                    f"Box with {n_actions} entries, one per action"
                )
            space = space["observation"]
        if not isinstance(space, spaces.Box):
            raise ValueError(f"agent {agent!r}: observation space must be a Box, got {space}")
        obs_dims[agent] = int(np.prod(space.shape))
    if len(set(obs_dims.values())) > 1:
        raise ValueError(f"observation size mismatch between agents: the shared actor needs one size ({obs_dims})")
    if len(set(masked.values())) > 1:
        raise ValueError(f"either all agents or none must have action masks ({masked})")

    if not hasattr(env, "state_space") or not callable(getattr(env, "state", None)):
        raise ValueError("the centralized critic needs env.state() and env.state_space")
    return EnvSpec(
        agents=agents,
        obs_dim=obs_dims[agents[0]],
        n_actions=n_actions,
        state_dim=int(np.prod(env.state_space.shape)),
        has_action_mask=masked[agents[0]],
    )


def read_observations(spec: EnvSpec, observations: dict, where: str) -> tuple[np.ndarray, np.ndarray]:
    """One env's observation dict -> (obs [n_agents, obs_dim] float32, mask [n_agents, n_actions] bool).

    Without action masks every action is allowed, so downstream code has one path. ``where`` names the
    env copy and step in error messages.
    """
    obs = np.empty((spec.n_agents, spec.obs_dim), dtype=np.float32)
    mask = np.ones((spec.n_agents, spec.n_actions), dtype=bool)
    for k, agent in enumerate(spec.agents):
        if agent not in observations:
            raise ValueError(
                f"{where}: no observation for agent {agent!r}; MAPPO needs every agent in "
                f"possible_agents present for the whole episode"
            )
        value = observations[agent]
        if spec.has_action_mask:
            agent_mask = np.asarray(value["action_mask"]).reshape(-1)
            if agent_mask.size != spec.n_actions:
                raise ValueError(
                    f"{where}: action mask of agent {agent!r} has {agent_mask.size} entries, expected {spec.n_actions}"
                )
            mask[k] = agent_mask != 0
            if not mask[k].any():
                raise ValueError(f"{where}: action mask of agent {agent!r} forbids every action")
            value = value["observation"]
        flat = np.asarray(value, dtype=np.float32).reshape(-1)
        if flat.size != spec.obs_dim:
            raise ValueError(f"{where}: observation of agent {agent!r} has {flat.size} values, expected {spec.obs_dim}")
        obs[k] = flat
    return obs, mask


def _read_state(spec: EnvSpec, env: Any, where: str) -> np.ndarray:
    state = np.asarray(env.state(), dtype=np.float32).reshape(-1)
    if state.size != spec.state_dim:
        raise ValueError(f"{where}: env.state() has {state.size} values, state_space says {spec.state_dim}")
    return state


def _all_or_none(flags: dict, agents: Sequence[str], what: str, where: str) -> bool:
    values = [bool(flags.get(a, False)) for a in agents]
    if any(values) and not all(values):
        raise ValueError(
            f"{where}: only some agents have {what} ({dict(zip(agents, values))}); "
            f"MAPPO needs all agents to end their episode together"
        )
    return values[0]


@dataclass
class VecStep:
    """The result of stepping every env copy once. Leading axis: env copy."""

    obs: np.ndarray  # [E, A, obs_dim]; the first observation of the next episode where one ended
    masks: np.ndarray  # [E, A, n_actions] bool, matching obs
    states: np.ndarray  # [E, state_dim], matching obs
    rewards: np.ndarray  # [E, A]
    terminated: np.ndarray  # [E] bool
    truncated: np.ndarray  # [E] bool
    final_obs: np.ndarray  # [E, A, obs_dim]; last observation of the episode that ended (else = obs)
    final_states: np.ndarray  # [E, state_dim]; likewise
    episodes: list[dict]  # finished episodes: {"env", "return", "length", "metrics"}

    @staticmethod
    def concat(parts: Sequence[VecStep]) -> VecStep:
        arrays = {
            f.name: np.concatenate([getattr(p, f.name) for p in parts])
            for f in dataclasses.fields(VecStep)
            if f.name != "episodes"
        }
        return VecStep(**arrays, episodes=[ep for p in parts for ep in p.episodes])


class SyncParallelVecEnv:
    """A batch of ParallelEnv copies stepped one after another in this process, with auto-reset.

    ``first_index`` is the global index of the first copy, so that a slice run inside a subprocess
    worker names the right copy in errors and episode records.
    """

    def __init__(self, env_fn: EnvFn, n_envs: int, spec: EnvSpec, first_index: int = 0):
        self.envs = [env_fn() for _ in range(n_envs)]
        self.spec = spec
        self.first_index = first_index
        self.ep_returns = np.zeros((n_envs, spec.n_agents), dtype=np.float64)
        self.ep_lengths = np.zeros(n_envs, dtype=np.int64)

    def _where(self, i: int) -> str:
        return f"env copy {self.first_index + i}, episode step {self.ep_lengths[i]}"

    def _reset_one(self, i: int, seed: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        observations, _ = self.envs[i].reset(seed=seed)
        self.ep_returns[i] = 0.0
        self.ep_lengths[i] = 0
        if not self.envs[i].agents:
            raise ValueError(f"{self._where(i)}: reset() returned zero agents")
        obs, mask = read_observations(self.spec, observations, self._where(i))
        return obs, mask, _read_state(self.spec, self.envs[i], self._where(i))

    def reset(self, seeds: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        obs, masks, states = zip(*(self._reset_one(i, int(s)) for i, s in enumerate(seeds)))
        return np.stack(obs), np.stack(masks), np.stack(states)

    def step(self, actions: np.ndarray) -> VecStep:
        agents = self.spec.agents
        out = {
            name: []
            for name in ("obs", "masks", "states", "rewards", "terminated", "truncated", "final_obs", "final_states")
        }
        episodes = []
        for i, env in enumerate(self.envs):
            observations, rewards, terms, truncs, infos = env.step(
                {a: int(actions[i, k]) for k, a in enumerate(agents)}
            )
            self.ep_lengths[i] += 1
            where = self._where(i)
            reward = np.array([float(rewards[a]) for a in agents], dtype=np.float32)
            self.ep_returns[i] += reward
            terminated = _all_or_none(terms, agents, "terminated", where)
            truncated = _all_or_none(truncs, agents, "been truncated", where)
            obs, mask = (
                read_observations(self.spec, observations, where)
                if not (terminated or truncated)
                else _read_final_observations(self.spec, observations, where)
            )
            state = _read_state(self.spec, env, where)
            final_obs, final_state = obs, state
            if terminated or truncated:
                episodes.append(
                    {
                        "env": self.first_index + i,
                        "return": float(self.ep_returns[i].mean()),
                        "length": int(self.ep_lengths[i]),
                        "metrics": _episode_metrics(infos, agents),
                    }
                )
                obs, mask, state = self._reset_one(i, None)  # unseeded: the env's own RNG carries on
            for name, value in (
                ("obs", obs),
                ("masks", mask),
                ("states", state),
                ("rewards", reward),
                ("terminated", terminated),
                ("truncated", truncated),
                ("final_obs", final_obs),
                ("final_states", final_state),
            ):
                out[name].append(value)
        return VecStep(**{name: np.stack(values) for name, values in out.items()}, episodes=episodes)

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _read_final_observations(spec: EnvSpec, observations: dict, where: str) -> tuple[np.ndarray, np.ndarray]:
    # The last observation of an episode only feeds the critic (truncation bootstrap), never the actor,
    # so an all-zero action mask there is legitimate: ignore masks.
    unmasked = {a: (o["observation"] if spec.has_action_mask else o) for a, o in observations.items()}
    return read_observations(dataclasses.replace(spec, has_action_mask=False), unmasked, where)


def _episode_metrics(infos: dict, agents: Sequence[str]) -> dict[str, float]:
    """Numeric entries of infos[agent]["episode"]["metrics"], averaged over the agents that report them."""
    collected = defaultdict(list)
    for agent in agents:
        metrics = (infos.get(agent) or {}).get("episode", {}).get("metrics", {})
        for key, value in metrics.items():
            if isinstance(value, (int, float, np.number)):
                collected[key].append(float(value))
    return {key: float(np.mean(values)) for key, values in collected.items()}


def _subproc_worker(conn: Any, env_fn_blob: bytes, n_envs: int, first_index: int, spec: EnvSpec) -> None:
    torch.set_num_threads(1)  # the worker only steps envs; don't let torch fight the main process for cores
    vec = None
    try:
        vec = SyncParallelVecEnv(cloudpickle.loads(env_fn_blob), n_envs, spec, first_index)
        while True:
            command, args = conn.recv()
            if command == "close":
                break
            try:
                conn.send(("ok", getattr(vec, command)(*args)))
            except Exception as err:
                conn.send(("error", (err, traceback.format_exc())))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        if vec is not None:
            vec.close()
        conn.close()


class SubprocParallelVecEnv:
    """The env copies split into slices, each stepped by a SyncParallelVecEnv in its own process.

    It pays when one env step costs much more than the pipe round trip (~50-100 us), i.e. for heavy
    simulators; for light envs the sync version is faster. Results are identical to the sync version
    because every copy gets the same seed whichever worker runs it.
    """

    def __init__(self, env_fn: EnvFn, n_envs: int, spec: EnvSpec, n_workers: int, start_method: str):
        ctx = mp.get_context(start_method)
        if start_method == "forkserver":
            # The server imports torch and this module once; each worker is then a cheap fork of it
            # instead of a fresh interpreter importing torch (seconds per worker).
            ctx.set_forkserver_preload([__name__])
        self.slices = list(np.array_split(np.arange(n_envs), min(n_workers, n_envs)))
        blob = cloudpickle.dumps(env_fn)
        self.conns, self.processes = [], []
        for indices in self.slices:
            parent, child = ctx.Pipe()
            process = ctx.Process(
                target=_subproc_worker, args=(child, blob, len(indices), int(indices[0]), spec), daemon=True
            )
            process.start()
            child.close()
            self.conns.append(parent)
            self.processes.append(process)

    def _call(self, command: str, args_per_worker: Sequence[tuple]) -> list[Any]:
        for conn, args in zip(self.conns, args_per_worker):
            conn.send((command, args))
        replies = [conn.recv() for conn in self.conns]
        for status, value in replies:
            if status == "error":
                err, trace = value
                raise err from RuntimeError(f"in a subprocess env worker:\n{trace}")
        return [value for _, value in replies]

    def reset(self, seeds: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        parts = self._call("reset", [([int(seeds[i]) for i in s],) for s in self.slices])
        return tuple(np.concatenate(arrays) for arrays in zip(*parts))

    def step(self, actions: np.ndarray) -> VecStep:
        return VecStep.concat(self._call("step", [(actions[s],) for s in self.slices]))

    def close(self) -> None:
        for conn in self.conns:
            try:
                conn.send(("close", ()))
            except (BrokenPipeError, OSError):
                pass
        for process in self.processes:
            process.join(timeout=5)
            if process.is_alive():
                process.terminate()
