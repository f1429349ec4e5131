"""City-scale dispatch: one episode of each dispatcher, printing its decision time per step (mean, 99th percentile
and max, in ms of CPU time on one core) and its service: requests served and abandoned, mean wait and mean
in-vehicle time (in steps).

By default the env is the Helsinki road network (166 nodes, 10 s steps) with ``--vehicles`` of capacity 4 and
``--per-hour`` requests drawn by building floor area for ``--minutes``, requests leaving after ``--max-wait``
steps (the env's ``max_wait``, which the dispatchers' windows default to). ``--task NAME --steps N`` plays the
first N steps of a named task instead (``--task fleet_n1000 --steps 60``: the largest fleet docs/city.md states).

    python benchmarks/city_dispatch.py [--vehicles 200] [--per-hour 3000] [--minutes 60] [--max-wait 30]
        [--task NAME --steps N] [--planners insertion_knn,batch_assign,dispatch] [--every 3] [--seed 0]
        [--profile batch_assign]

``--every``: batch_assign's batch interval in steps (its default 3, 30 s; 1 re-assigns every step).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np

from masp.algos.planners.registry import make_planner
from masp.demand.buildings import building_weights
from masp.demand.generator import FLAT, NodeDemand
from masp.envs import shuttle_v0
from masp.networks.osm import helsinki, helsinki_extract

STEP_SECONDS = 10
CORE = dict(observation="full", action_mode="stop", stay_action=True, guidance="off", reward="service")


def city_env(vehicles: int, per_hour: float, minutes: float, max_wait: int):
    """The Helsinki env: ``vehicles`` of capacity 4, ``per_hour`` requests for ``minutes``, ``max_wait`` steps."""
    osm = helsinki(step_seconds=STEP_SECONDS)
    steps = int(minutes * 60 / STEP_SECONDS)
    demand = NodeDemand(building_weights(osm, helsinki_extract()), per_hour * STEP_SECONDS / 3600, STEP_SECONDS, FLAT)
    options = dict(network=osm.network, n_shuttles=vehicles, capacity=4, node_demand=demand, demand="poisson")
    options.update(CORE, poisson_horizon=steps, max_cycles=steps + 4 * max_wait, max_wait=max_wait)
    return shuttle_v0.parallel_env(**options)


def play(name: str, env, seed: int, planner_options: dict) -> dict:
    """One episode of planner ``name``: its CPU time per decision, and the episode's service figures."""
    policy = make_planner(name, **planner_options)
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed)
    spent = []
    while env.agents:
        start = time.process_time()
        actions = policy.act(observations, infos)
        spent.append(time.process_time() - start)
        observations, _, _, _, infos = env.step(actions)
    metrics = next(iter(infos.values()))["episode"]["metrics"]
    ms = 1000 * np.array(spent)
    return {
        "ms_mean": ms.mean(),
        "ms_p99": np.percentile(ms, 99),
        "ms_max": ms.max(),
        "requests": metrics["requests"],
        "served": metrics["served"],
        "abandoned": metrics["abandoned"],
        "unserved": metrics["unserved"],
        "mean_wait": metrics["mean_wait"],
        "mean_in_vehicle": metrics["mean_in_vehicle"],
        "fallbacks": getattr(policy, "fallbacks", None),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vehicles", type=int, default=200)
    parser.add_argument("--per-hour", type=float, default=3000)
    parser.add_argument("--minutes", type=float, default=60)
    parser.add_argument("--max-wait", type=int, default=30)
    parser.add_argument("--planners", default="insertion_knn,batch_assign,dispatch")
    parser.add_argument("--every", type=int, default=3, help="batch_assign's steps between batches")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--profile", default=None, help="a planner to run under cProfile (its top 25 calls)")
    parser.add_argument("--task", default=None, help="a named task's env instead of the Helsinki one built here")
    parser.add_argument("--steps", type=int, default=None, help="with --task: its first this many steps")
    args = parser.parse_args()
    if args.task is None:
        env = city_env(args.vehicles, args.per_hour, args.minutes, args.max_wait)
        print(
            f"Helsinki, {args.vehicles} vehicles of capacity 4, {args.per_hour:.0f} requests/hour for "
            f"{args.minutes:g} min of {STEP_SECONDS} s steps; max_wait {args.max_wait} steps"
        )
    else:
        limit = {} if args.steps is None else {"max_cycles": args.steps}
        env = shuttle_v0.parallel_env(task=args.task, **limit)
        print(f"task {args.task}, {env.config.n_shuttles} vehicles, {env.config.max_cycles} steps")
    print(f"{'planner':14} {'ms mean':>8} {'ms p99':>8} {'ms max':>8} {'requests':>8} {'served':>7} {'abandoned':>9}"
          f" {'unserved':>8} {'wait':>6} {'in-veh':>6} {'fallbacks':>9}")  # fmt: skip
    for name in args.planners.split(","):
        options = {"every": args.every} if name == "batch_assign" else {}
        if name == args.profile:
            profiler = cProfile.Profile()
            row = profiler.runcall(play, name, env, args.seed, options)
            pstats.Stats(profiler).sort_stats("cumulative").print_stats(25)
        else:
            row = play(name, env, args.seed, options)
        print(
            f"{name:14} {row['ms_mean']:8.1f} {row['ms_p99']:8.1f} {row['ms_max']:8.1f} {row['requests']:8d} "
            f"{row['served']:7d} {row['abandoned']:9d} {row['unserved']:8d} {row['mean_wait']:6.1f} "
            f"{row['mean_in_vehicle']:6.1f} {'-' if row['fallbacks'] is None else row['fallbacks']:>9}",
            flush=True,
        )


if __name__ == "__main__":
    main()
