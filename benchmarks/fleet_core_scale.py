"""The array fleet core on road networks: env steps per CPU-second of the 1,000-vehicle task at B = 1 (the
issue's goal: at least 100) with where its time goes, and vehicle-steps per CPU-second of a fleet on a random
network at B = 1 ... 1024, with observations and action masks, and memory per copy.

Uniform random allowed actions, drawn outside the timed calls; finished copies reset in the step (counted).
The network's tables (all-pairs times and next hops, the position tables) are made before the timing.

    python benchmarks/fleet_core_scale.py [--large-steps 100] [--nodes 400] [--vehicles 16]
        [--copies 1,16,256,1024] [--steps 100] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

from fleet_core_speed import timed_steps  # the same timed loop (benchmarks/ is on the path)

from masp.envs import shuttle_v0
from masp.envs.fleet.network_motion import network_motion
from masp.envs.fleet.state import bytes_per_copy
from masp.networks import random_network

LARGE_TASK = "fleet_n1000"
GOAL_STEPS_PER_SECOND = 100


def memory_per_copy(envs) -> int:
    state = envs._state
    return bytes_per_copy(envs.config, state.request_columns, state.places.view_floats)


def large_task(steps: int, profile: bool) -> None:
    start = time.process_time()
    envs = shuttle_v0.vector_env(task=LARGE_TASK, num_envs=1)
    built = time.process_time() - start
    spent = timed_steps(envs, steps)
    rate = steps / spent
    waiting = int(envs._state.n_waiting[0])
    print(
        f"{LARGE_TASK}: {envs.config.n_shuttles} vehicles on {envs.network}, each observing its "
        f"{envs.others_observed} nearest others, B = 1: {rate:,.1f} env steps per "
        f"CPU-second ({rate * envs.config.n_shuttles:,.0f} vehicle-steps; goal {GOAL_STEPS_PER_SECOND}), "
        f"{memory_per_copy(envs) / 1024**2:.1f} MiB per copy, {waiting} waiting at the end, tables made in "
        f"{built:.1f} s"
    )
    if profile or rate < GOAL_STEPS_PER_SECOND:
        profiler = cProfile.Profile()
        profiler.enable()
        timed_steps(envs, max(10, steps // 5), warm_up=0, seed=1)
        profiler.disable()
        print(f"\nprofile: {LARGE_TASK}, B = 1 (the functions with the most time of their own)")
        pstats.Stats(profiler).sort_stats("tottime").print_stats(12)


def network_fleet(nodes: int, vehicles: int, copies: list[int], steps: int) -> None:
    network = random_network(nodes, seed=0)
    network_motion(network)  # the tables (all-pairs and positions), made once before any timing
    print(f"\nfleet_n16's options, {vehicles} vehicles on random_network({nodes}, seed=0): {network}")
    print(f"{'B':>5} {'veh-steps/CPU-s':>16} {'memory/copy':>12}")
    for b in copies:
        envs = shuttle_v0.vector_env(task="fleet_n16", num_envs=b, network=network, n_shuttles=vehicles)
        rate = b * vehicles * steps / timed_steps(envs, steps)
        print(f"{b:>5} {rate:>16,.0f} {memory_per_copy(envs) / 1024:>8.1f} KiB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--large-steps", type=int, default=100, help="timed steps of the 1,000-vehicle task")
    parser.add_argument("--nodes", type=int, default=400)
    parser.add_argument("--vehicles", type=int, default=16)
    parser.add_argument("--copies", default="1,16,256,1024", help="comma-separated B values")
    parser.add_argument("--steps", type=int, default=100, help="timed steps at each B")
    parser.add_argument("--profile", action="store_true", help="profile the large task even when it meets the goal")
    args = parser.parse_args()
    large_task(args.large_steps, args.profile)
    network_fleet(args.nodes, args.vehicles, [int(b) for b in args.copies.split(",")], args.steps)


if __name__ == "__main__":
    main()
