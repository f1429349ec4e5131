"""Env steps per CPU-second of the PettingZoo face on the array core (``parallel_env(backend="core")``,
``FleetParallelEnv``) beside today's per-object env (``ShuttleParallelEnv``), the loop a PettingZoo user writes.

Both play the same seeds with uniform random allowed actions read from the dict observation's masks (drawn
outside the timed calls) and ``reset()`` a finished episode (timed with the steps). Each round times both
faces, alternately, so that the ratio compares like with like on a machine whose speed drifts; the best
round of each is printed. ``--profile TASK`` prints where the core face's step goes (cProfile, own time).

    python benchmarks/fleet_parallel_speed.py [--tasks fleet_n4,fleet_n8,fleet_n16] [--steps 1000] [--rounds 3]
        [--profile fleet_n4]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np

from masp.envs import shuttle_v0


def random_actions(env, observations: dict, rng: np.random.Generator) -> dict[str, int]:
    """A uniformly random allowed action of each live agent, from its observation's mask."""
    masks = np.stack([observations[agent]["action_mask"] for agent in env.agents])
    return dict(zip(env.agents, (rng.random(masks.shape) * masks).argmax(-1).tolist()))


def steps_per_second(task: str, backend: str, steps: int, seed: int = 0) -> float:
    """Env steps (resets included in the time) per CPU-second of ``steps`` steps."""
    env = shuttle_v0.parallel_env(task=task, backend=backend)
    observations, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    spent = 0.0
    for _ in range(steps):
        actions = random_actions(env, observations, rng)
        start = time.process_time()
        observations, *_ = env.step(actions)
        if not env.agents:
            observations, _ = env.reset()
        spent += time.process_time() - start
    return steps / spent


def profile(task: str, steps: int) -> None:
    env = shuttle_v0.parallel_env(task=task, backend="core")
    observations, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    profiler = cProfile.Profile()
    for _ in range(steps):
        actions = random_actions(env, observations, rng)
        profiler.enable()
        observations, *_ = env.step(actions)
        if not env.agents:
            observations, _ = env.reset()
        profiler.disable()
    print(f"\nprofile: the core face on {task}, {steps} steps")
    pstats.Stats(profiler).sort_stats("tottime").print_stats(20)
    pstats.Stats(profiler).sort_stats("cumtime").print_stats(25)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="fleet_n4,fleet_n8,fleet_n16")
    parser.add_argument("--steps", type=int, default=1000, help="timed steps of each face per round")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds; the best of each is shown")
    parser.add_argument("--profile", default="", help="a task to profile the core face on after the table")
    args = parser.parse_args()
    print(f"{'task':<10} {'core steps/s':>13} {'today steps/s':>14} {'ratio':>7}  {'us/step core / today':>21}")
    for task in args.tasks.split(","):
        best = {"core": 0.0, "objects": 0.0}
        for _ in range(args.rounds):
            for backend in best:
                best[backend] = max(best[backend], steps_per_second(task, backend, args.steps))
        core, today = best["core"], best["objects"]
        per_step = f"{1e6 / core:>9.0f} / {1e6 / today:.0f}"
        print(f"{task:<10} {core:>13,.0f} {today:>14,.0f} {core / today:>6.2f}x  {per_step}")
    if args.profile:
        profile(args.profile, args.steps)


if __name__ == "__main__":
    main()
