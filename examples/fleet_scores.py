"""masp's own scores of a TorchRL example's policy: seeded episodes on the numpy face of the example's task.

``first_episodes(choose, task, episodes)`` plays copy i of ``shuttle_v0.vector_env`` on seed 1000 + i (as
``parallel_env`` with that seed) until every copy has ended once, each step's actions from ``choose(observations)``
(the numpy face's observation dict in, [copies, shuttles] actions out), and returns each copy's episode metrics;
``print_scores`` prints them beside uniformly random valid actions. ``greedy(net)`` is such a ``choose``: the best
allowed action by ``net``'s per-vehicle scores (an actor's logits, a Q-network's values). W, IV and W + IV are
means over the passengers served, so read them beside "served". ``mean_episode_reward`` summarises a collected
batch for the examples' progress lines.
"""

import numpy as np
import torch

from masp.envs import shuttle_v0


def greedy(net):
    """The actions of the highest of ``net``'s [copies, shuttles, actions] outputs among the allowed ones."""

    def choose(observations: dict) -> np.ndarray:
        mask = torch.as_tensor(observations["action_mask"]).bool()
        with torch.no_grad():
            scores = net(torch.as_tensor(observations["observation"]))
        return scores.masked_fill(~mask, float("-inf")).argmax(-1).numpy()

    return choose


def mean_episode_reward(batch, group: str) -> str:
    """The mean reward of the episodes that ended in a collector's ``batch`` (each averaged over the ``group``'s
    agents, from its ``RewardSum``), and how many, as the progress line prints it."""
    done = batch["next", "done"].squeeze(-1)  # the steps that ended a copy's episode
    returns = batch["next", group, "episode_reward"][done].mean(-2)
    return f"{returns.mean().item():8.2f} over {len(returns)} episodes" if len(returns) else "     (no episode ended)"


def first_episodes(choose, task: str, episodes: int) -> list[dict]:
    faces = shuttle_v0.vector_env(task=task, num_envs=episodes)
    observations, _ = faces.reset(seed=1000)
    metrics = {}
    while len(metrics) < episodes:
        observations, _, _, _, infos = faces.step(choose(observations))
        for copy, episode in zip(infos["ended"].tolist(), infos["episode"]):
            metrics.setdefault(copy, episode["metrics"])
    return list(metrics.values())


def random_valid(seed: int):
    rng = np.random.default_rng(seed)
    return lambda observations: (rng.random(observations["action_mask"].shape) * observations["action_mask"]).argmax(-1)


def print_scores(name: str, choose, task: str, episodes: int, seed: int) -> None:
    """``choose(observations)``: the trained policy's actions; printed beside random valid actions."""
    print(f"\nmasp metrics over {episodes} seeded episodes (means over served passengers, then episodes)")
    print(f"{'policy':>14} {'served':>12} {'wait W':>8} {'in-veh IV':>10} {'W+IV':>8}")
    for label, policy in ((name, choose), ("random valid", random_valid(seed))):
        runs = first_episodes(policy, task, episodes)
        served = f"{sum(m['served'] for m in runs)}/{sum(m['requests'] for m in runs)}"
        keys = ("mean_wait", "mean_in_vehicle", "mean_service")
        wait, ride, service = (np.nanmean([m[key] for m in runs]) for key in keys)
        print(f"{label:>14} {served:>12} {wait:8.2f} {ride:10.2f} {service:8.2f}")
