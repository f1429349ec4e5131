"""Vehicle-steps per CPU-second of the array fleet core (``shuttle_v0.vector_env``) beside today's per-object
env, with observations and action masks, on the fleet tasks, and the core's memory per copy.

Both play uniform random allowed actions (drawn outside the timed calls) and reset finished episodes (the core
in its step, today's env by ``reset()``, counted). Today's env is ``--reference-envs`` envs stepped in a loop,
the way B of them would be: its cost per vehicle-step does not depend on B. Both are measured in the same run,
so the ratio compares like with like on this machine.

    python benchmarks/fleet_core_speed.py [--tasks fleet_n4,fleet_n8,fleet_n16] [--copies 1,16,256,1024,4096]
        [--steps 100] [--reference-steps 300] [--profile fleet_n16:1024] [--options poisson_horizon=200]

``--options`` changes every task's env options (both envs), e.g. a longer Poisson horizon: more requests per
episode at the same rate, so the same number of passengers live at any step in the timed window.
"""

from __future__ import annotations

import argparse
import ast
import cProfile
import pstats
import time

import numpy as np

from masp.envs import shuttle_v0
from masp.envs.fleet.state import bytes_per_copy


def random_actions(masks: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """[..., N] a uniformly random allowed action of each vehicle."""
    return (rng.random(masks.shape) * masks).argmax(-1)


def timed_steps(envs, steps: int, warm_up: int = 10, seed: int = 0) -> float:
    """CPU-seconds of ``steps`` steps of ``envs`` after ``warm_up`` untimed ones (the motion table, the first
    slots), random allowed actions drawn outside the timed calls."""
    observations, _ = envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(warm_up):
        observations, *_ = envs.step(random_actions(observations["action_mask"], rng))
    spent = 0.0
    for _ in range(steps):
        actions = random_actions(observations["action_mask"], rng)
        start = time.process_time()
        observations, *_ = envs.step(actions)
        spent += time.process_time() - start
    return spent


def core_rate(task: str, copies: int, steps: int, options: dict, seed: int = 0) -> tuple[float, int]:
    """(vehicle-steps per CPU-second of ``vector_env``'s steps, bytes per copy at the columns it reached)."""
    envs = shuttle_v0.vector_env(task=task, num_envs=copies, **options)
    spent = timed_steps(envs, steps, seed=seed)
    vehicles = envs.config.n_shuttles
    return copies * vehicles * steps / spent, bytes_per_copy(envs.config, envs._state.request_columns)


def reference_rate(task: str, n_envs: int, steps: int, options: dict, seed: int = 0) -> float:
    """Vehicle-steps per CPU-second of ``n_envs`` per-object envs stepped in a loop (``steps`` steps each)."""
    envs = [shuttle_v0.parallel_env(task=task, **options) for _ in range(n_envs)]
    observations = [env.reset(seed=seed + b)[0] for b, env in enumerate(envs)]
    agents = envs[0].possible_agents
    rng = np.random.default_rng(seed)
    spent = 0.0
    for _ in range(steps):
        for b, env in enumerate(envs):
            masks = np.stack([observations[b][a]["action_mask"] for a in agents])
            actions = dict(zip(agents, random_actions(masks, rng).tolist()))
            start = time.process_time()
            observations[b], *_ = env.step(actions)
            if not env.agents:
                observations[b], _ = env.reset()
            spent += time.process_time() - start
    return n_envs * len(agents) * steps / spent


def profile(task: str, copies: int, steps: int, options: dict) -> None:
    """Where a step's time goes: the functions with the most time of their own."""
    envs = shuttle_v0.vector_env(task=task, num_envs=copies, **options)
    observations, _ = envs.reset(seed=0)
    rng = np.random.default_rng(0)
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(steps):
        observations, *_ = envs.step(random_actions(observations["action_mask"], rng))  # (its own line below)
    profiler.disable()
    print(f"\nprofile: {task}, B = {copies}, {steps} steps")
    pstats.Stats(profiler).sort_stats("tottime").print_stats(15)


def env_options(text: str) -> dict:
    """``"a=1,b=0.5"`` as ``{"a": 1, "b": 0.5}`` (each value a Python literal)."""
    pairs = (item.split("=", 1) for item in text.split(",") if item)
    return {name.strip(): ast.literal_eval(value.strip()) for name, value in pairs}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="fleet_n4,fleet_n8,fleet_n16")
    parser.add_argument("--copies", default="1,16,256,1024,4096", help="comma-separated B values")
    parser.add_argument("--steps", type=int, default=100, help="timed steps of the core at each B")
    parser.add_argument("--reference-steps", type=int, default=300, help="timed steps of each per-object env")
    parser.add_argument("--reference-envs", type=int, default=4, help="per-object envs stepped in a loop")
    parser.add_argument("--profile", default="", help="TASK:B to profile after the table, e.g. fleet_n16:1024")
    parser.add_argument("--options", default="", help="NAME=VALUE,... env options, e.g. poisson_horizon=200")
    args = parser.parse_args()
    options = env_options(args.options)
    print(f"{'task':<10} {'B':>5} {'core veh-steps/CPU-s':>21} {'today':>9} {'ratio':>7} {'memory/copy':>12}")
    for task in args.tasks.split(","):
        today = reference_rate(task, args.reference_envs, args.reference_steps, options)
        for copies in map(int, args.copies.split(",")):
            rate, nbytes = core_rate(task, copies, args.steps, options)
            ratio = rate / today
            print(f"{task:<10} {copies:>5} {rate:>21,.0f} {today:>9,.0f} {ratio:>6.1f}x {nbytes / 1024:>8.1f} KiB")
    if args.profile:
        task, copies = args.profile.split(":")
        profile(task, int(copies), args.steps, options)


if __name__ == "__main__":
    main()
