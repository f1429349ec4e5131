"""City-scale dispatch: one episode of each dispatcher on the Helsinki road network (166 nodes, 10 s steps) with
200 vehicles of capacity 4 and about 3,000 requests an hour drawn by building floor area, printing each one's
decision time per step (mean and 99th percentile, in ms of CPU time on one core) and its service: requests served
and abandoned, mean wait and mean in-vehicle time (in steps).

Requests leave after ``--max-wait`` steps (the env's ``max_wait``, which the dispatchers' windows default to)
where the array core plays it; on a core without it the env runs with none and the dispatchers get
``max_wait`` as their own option, so that their windows still bind (the script says which it did).

    python benchmarks/city_dispatch.py [--vehicles 200] [--per-hour 3000] [--minutes 60] [--max-wait 30]
        [--planners insertion_knn,batch_assign,dispatch] [--every 3] [--seed 0] [--profile batch_assign]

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
    """The Helsinki env, and whether it plays ``max_wait`` itself."""
    osm = helsinki(step_seconds=STEP_SECONDS)
    steps = int(minutes * 60 / STEP_SECONDS)
    demand = NodeDemand(building_weights(osm, helsinki_extract()), per_hour * STEP_SECONDS / 3600, STEP_SECONDS, FLAT)
    options = dict(network=osm.network, n_shuttles=vehicles, capacity=4, node_demand=demand, demand="poisson")
    options.update(CORE, poisson_horizon=steps, max_cycles=steps + 4 * max_wait)
    try:
        return shuttle_v0.parallel_env(**options, max_wait=max_wait), True
    except ValueError as error:
        if "max_wait" not in str(error):
            raise
        return shuttle_v0.parallel_env(**options), False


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
    args = parser.parse_args()
    env, env_waits = city_env(args.vehicles, args.per_hour, args.minutes, args.max_wait)
    planner_options = {} if env_waits else {"max_wait": args.max_wait}
    print(
        f"Helsinki, {args.vehicles} vehicles of capacity 4, {args.per_hour:.0f} requests/hour for {args.minutes:g} "
        f"min of {STEP_SECONDS} s steps; max_wait {args.max_wait} steps "
        + ("(the env's)" if env_waits else "(the dispatchers' option only: this env core has no max_wait)")
    )
    print(f"{'planner':14} {'ms mean':>8} {'ms p99':>8} {'ms max':>8} {'requests':>8} {'served':>7} {'abandoned':>9}"
          f" {'unserved':>8} {'wait':>6} {'in-veh':>6} {'fallbacks':>9}")  # fmt: skip
    for name in args.planners.split(","):
        options = {} if name == "dispatch" else planner_options  # dispatch has no windows
        if name == "batch_assign":
            options = {**options, "every": args.every}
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
