"""Recording what a policy does, labelled by an expert: the data behind behaviour cloning and DAgger.

``LabellingPolicy`` executes one policy (with DART noise) while another labels every step, and
``record_fleet`` records the labelled steps of a whole fleet as arrays for a shared actor. Both go
through the one episode loop, ``masp.core.episode.play_episode``. The single-shuttle trajectories that
GAIL reads are built on the same pieces in ``masp.algos.gail.demonstrations``. Nothing here needs torch,
SB3 or imitation.
"""

from __future__ import annotations

import functools
import itertools
import math
import sys
from typing import Any

import gymnasium
import numpy as np
from tqdm.auto import tqdm

from masp.algos.planners.registry import make_planner
from masp.core.episode import Policy, Step, play_episode
from masp.envs.shuttle.env import ShuttleParallelEnv

RECORD_CHUNK_EPISODES = 25  # record_fleet hands its workers this many episodes at a time


def make_expert(name: str, options: dict | None = None) -> Policy:
    """The planner ``name`` (with its ``options``) as an expert: its variant that acts on the present
    state only, so that its labels on states a learner visited are its own (see ``masp.algos.planners.registry``)."""
    return make_planner(name, markov=True, **(options or {}))


def observation_part(observation: Any) -> Any:
    """What a learner without action masking sees of an observation: a masked dict observation's
    ``"observation"`` entry (the mask is derived from the env state), anything else as it is."""
    return observation["observation"] if isinstance(observation, dict) else observation


def observation_space_part(space: Any) -> Any:
    """The space of ``observation_part``'s values for observations of ``space``."""
    return space["observation"] if isinstance(space, gymnasium.spaces.Dict) else space


def observation_array(obs: Any) -> np.ndarray:
    """The flat float32 observation a learner sees (``observation_part``)."""
    return np.asarray(observation_part(obs), dtype=np.float32)


class LabellingPolicy:
    """Executes one policy's actions and keeps another's as the labels: what DART and DAgger record.

    ``labeller`` (the expert) is asked at every step and its actions are kept in ``labels``; the
    ``executor``'s actions (the labeller's own when None; DAgger: the learner's, Ross et al. 2011) are
    executed, each replaced by a uniformly random one with probability ``noise`` (DART, Laskey et al.
    2017), so the data shows how the expert recovers from states it would never reach itself. The noise
    draws from ``rng`` across episodes, or with ``rng=None`` from a generator seeded with each episode's
    seed (so episodes can be recorded in any order, by any worker).
    """

    def __init__(
        self,
        labeller: Policy,
        executor: Policy | None = None,
        noise: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        if not 0.0 <= noise < 1.0:
            raise ValueError(f"noise must be in [0, 1), got {noise!r}")
        self.labeller, self.executor, self.noise, self.shared_rng = labeller, executor, noise, rng
        self.labels: dict[str, int] = {}

    def reset(self, env: Any, seed: int | None = None) -> None:
        self.env = env
        for driver in (self.labeller, self.executor):
            if driver is not None:
                driver.reset(env, seed)
        self.rng = self.shared_rng if self.shared_rng is not None else np.random.default_rng(seed)

    def act(self, observations: dict, infos: dict) -> dict[str, int]:
        self.labels = {agent: int(action) for agent, action in self.labeller.act(observations, infos).items()}
        executed = self.labels if self.executor is None else self.executor.act(observations, infos)
        return {agent: self._perturbed(agent, int(executed[agent])) for agent in self.env.agents}

    def _perturbed(self, agent: str, action: int) -> int:
        if self.noise and self.rng.random() < self.noise:
            return int(self.rng.integers(self.env.action_space(agent).n))
        return action


def record_fleet(
    env_kwargs: dict,
    policy: Policy | str,
    n_episodes: int,
    seed: int,
    noise: float = 0.0,
    executor: Policy | None = None,
    workers: int = 1,
    progress: bool = False,
    expert_options: dict | None = None,
) -> dict[str, np.ndarray]:
    """Every shuttle's observation, action mask and ``policy``'s action at every step of ``n_episodes``
    episodes of ``ShuttleParallelEnv(**env_kwargs)`` (any fleet size), for cloning a shared actor.

    Returns ``obs`` (steps, shuttles, D), ``masks`` (steps, shuttles, A; all ones without action masks)
    and ``actions`` (steps, shuttles), plus ``mean_service``, the W+IV of each episode. ``noise`` and
    ``executor``: see ``LabellingPolicy`` (``policy`` labels). Episode ``i`` is seeded ``seed + i``
    (demand and noise), so ``workers`` processes (a planner named by its registry name) record exactly what
    one does (an ``executor`` is pickled to each: its ``reset`` must seed it from the episode's seed, as
    ``MAPPOPolicy``'s does). ``progress``: a bar over episodes. ``expert_options``: the options
    of the planner named by ``policy`` (e.g. a look-ahead planner's ``scenarios``).
    """
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if workers > 1 and n_episodes > 1 and not isinstance(policy, str):
        raise ValueError("record_fleet with workers > 1 needs the expert by name")
    bar = tqdm(
        total=n_episodes,
        desc=f"record {policy if isinstance(policy, str) else 'episodes'}",
        unit="episode",
        disable=not progress,
        leave=False,
    )
    if workers > 1 and n_episodes > 1:
        return _record_fleet_in_workers(
            env_kwargs, policy, expert_options, n_episodes, seed, noise, executor, workers, bar
        )
    expert = make_expert(policy, expert_options) if isinstance(policy, str) else policy
    driver = LabellingPolicy(expert, executor, noise)
    env = ShuttleParallelEnv(**env_kwargs)
    all_allowed = np.ones(env.config.n_actions, np.int8)
    obs_rows, mask_rows, action_rows, services = [], [], [], []

    def on_step(step: Step) -> None:
        agents = env.possible_agents
        obs_rows.append(np.stack([observation_array(step.observations[a]) for a in agents]))
        mask_rows.append(
            np.stack(
                [
                    step.observations[a]["action_mask"] if isinstance(step.observations[a], dict) else all_allowed
                    for a in agents
                ]
            )
        )
        action_rows.append([driver.labels[a] for a in agents])

    with bar:
        for episode in range(n_episodes):
            result = play_episode(env, driver, seed + episode, on_step=on_step)
            services.append(result.infos[env.possible_agents[0]]["episode"]["metrics"]["mean_service"])
            bar.update()
    return {
        "obs": np.stack(obs_rows).astype(np.float32),
        "masks": np.stack(mask_rows).astype(np.float32),
        "actions": np.asarray(action_rows, np.int64),
        "mean_service": np.asarray(services, np.float64),
    }


def _record_fleet_in_workers(
    env_kwargs: dict,
    expert: str,
    options: dict | None,
    n_episodes: int,
    seed: int,
    noise: float,
    executor: Policy | None,
    workers: int,
    bar,
) -> dict[str, np.ndarray]:
    from concurrent.futures import ProcessPoolExecutor

    # Small chunks, so the bar moves and the workers finish together.
    chunk = min(RECORD_CHUNK_EPISODES, math.ceil(n_episodes / workers))
    chunks = list(itertools.pairwise([*range(0, n_episodes, chunk), n_episodes]))
    sizes = [end - first for first, end in chunks]
    parts = []
    with ProcessPoolExecutor(min(workers, len(chunks)), initializer=_one_torch_thread) as pool, bar:
        record_chunk = functools.partial(
            record_fleet, env_kwargs, expert, noise=noise, executor=executor, expert_options=options
        )
        recorded = pool.map(record_chunk, sizes, [seed + first for first, _ in chunks])
        for size, part in zip(sizes, recorded, strict=True):
            parts.append(part)
            bar.update(size)
    return {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}


def _one_torch_thread() -> None:
    """A recording worker runs its executor's network on one thread: the workers are the parallelism, and a
    forked child must not use the thread pool of the parent's torch."""
    torch = sys.modules.get("torch")  # imported only where an executor brought it
    if torch is not None:
        torch.set_num_threads(1)
