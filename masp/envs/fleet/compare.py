"""The core and the per-object env played side by side on the same seeds and actions, every output compared:
the contract ``tests/test_fleet_core.py`` checks on a sample and ``benchmarks/fleet_core_equality.py`` on
thousands of episodes (and a way to find the first step where a change to either parts them)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..shuttle.env import ShuttleParallelEnv
from .vector import FleetVectorEnv


class Mismatch(AssertionError):
    """The core and the per-object env returned different things (the message says which, where and when)."""


@dataclass(frozen=True)
class Played:
    episodes: int  # episodes compared to their end
    terminated: int  # of them, those that ended with everyone served (the others hit the time limit)
    steps: int  # vector steps
    abandoned: int  # requests that left unserved after waiting max_wait steps, over the episodes compared


def choose(masks: np.ndarray, rng: np.random.Generator, greedy: float) -> np.ndarray:
    """[B, N] random allowed actions; with probability ``greedy`` each the first allowed stop, so that
    episodes end served as well as at the time limit."""
    actions = (rng.random(masks.shape) * masks).argmax(-1)
    stops = masks[..., 2:]
    first = np.where(stops.any(-1), 2 + stops.argmax(-1), actions)
    return np.where(rng.random(actions.shape) < greedy, first, actions)


def _same_metrics(core: dict, reference: dict) -> bool:
    """Equal key for key; a NaN mean equals a NaN mean."""
    return core.keys() == reference.keys() and all(
        core[k] == reference[k] or (isinstance(core[k], float) and math.isnan(core[k]) and math.isnan(reference[k]))
        for k in core
    )


def _check(same: bool, what: str, copy: int, step: int) -> None:
    if not same:
        raise Mismatch(f"{what} differ in copy {copy} at step {step}")


def play_both(task: str | None, copies: int, seed: int, episodes: int, greedy: float, **options) -> Played:
    """Play ``vector_env(task, num_envs=copies, **options)`` and one ``parallel_env`` per copy from
    ``reset(seed=seed)`` / ``reset(seed=seed + b)`` until every copy has ended ``episodes`` episodes (a
    per-object env then resets without a seed, as the core's copy does), with the same actions (``choose``),
    and raise ``Mismatch`` at the first observation, mask, ``state()``, reward, termination, truncation,
    final observation, return, length or metrics that differ."""
    vec = FleetVectorEnv(task=task, num_envs=copies, **options)
    masked = {**options, "action_masks": True}  # the face always returns masks; the observations are the same
    envs = [ShuttleParallelEnv(task=task, **masked) for _ in range(copies)]
    agents = envs[0].possible_agents
    observations, _ = vec.reset(seed=seed)
    reference = [env.reset(seed=seed + b)[0] for b, env in enumerate(envs)]
    rng = np.random.default_rng(seed)
    ended, terminated, abandoned, step = [0] * copies, 0, 0, 0
    while min(ended) < episodes:
        core_state = vec.state()
        for b, env in enumerate(envs):
            _check(np.array_equal(core_state[b], env.state()), "state()", b, step)
            for name in ("observation", "action_mask"):
                theirs = np.stack([reference[b][a][name] for a in agents])
                _check(np.array_equal(observations[name][b], theirs), f"{name}s", b, step)
        actions = choose(observations["action_mask"], rng, greedy)
        observations, rewards, terminations, truncations, infos = vec.step(actions)
        step += 1
        for b, env in enumerate(envs):
            obs, rew, term, trunc, info = env.step(dict(zip(agents, actions[b].tolist())))
            _check(rewards[b].tolist() == [rew[a] for a in agents], "rewards", b, step)
            _check(terminations[b].tolist() == [term[a] for a in agents], "terminations", b, step)
            _check(truncations[b].tolist() == [trunc[a] for a in agents], "truncations", b, step)
            _check((b in infos["ended"]) == (not env.agents), "episode ends", b, step)
            if env.agents:
                reference[b] = obs
                continue
            k = infos["ended"].tolist().index(b)
            episode, expected = infos["episode"][k], info[agents[0]]["episode"]
            final = np.stack([obs[a]["observation"] for a in agents])
            _check(np.array_equal(infos["final_observation"]["observation"][k], final), "final observations", b, step)
            _check(episode["r"].tolist() == [info[a]["episode"]["r"] for a in agents], "returns", b, step)
            _check(episode["l"] == expected["l"], "episode lengths", b, step)
            _check(_same_metrics(episode["metrics"], expected["metrics"]), "episode metrics", b, step)
            ended[b] += 1
            terminated += term[agents[0]]
            abandoned += expected["metrics"]["abandoned"]
            reference[b] = env.reset()[0]
    return Played(sum(ended), terminated, step, abandoned)
