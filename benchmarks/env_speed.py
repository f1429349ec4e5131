"""Environment steps per second with uniform random actions.

Configurations: the paper preset (faithful and fixed, PettingZoo parallel API and the Gymnasium view),
and fleets of N = 4, 16, 64 shuttles on larger grids with Poisson demand scaled with the fleet.
Prints one row per configuration; ``--json`` writes them too. The published env runs ~160-250 steps/s.

    python benchmarks/env_speed.py [--steps 100000] [--json results/env_speed.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from masp.envs import ShuttleGymEnv, shuttle_v0


def fleet(n: int, grid: int, rate: float, observation: str = "paper") -> dict:
    return dict(
        n_shuttles=n,
        grid_size=grid,
        demand="poisson",
        poisson_rate=rate,
        poisson_horizon=400,
        max_cycles=500,
        stay_action=True,
        observation=observation,
    )


CONFIGS = {
    "paper faithful (parallel)": dict(preset="paper", faithful=True),
    "paper fixed (parallel)": dict(preset="paper"),
    "paper fixed, full obs": dict(preset="paper", observation="full"),
    "N=4, 20x20, Poisson 0.4": fleet(4, 20, 0.4),
    "N=16, 40x40, Poisson 1.6": fleet(16, 40, 1.6),
    "N=64, 80x80, Poisson 6.4": fleet(64, 80, 6.4),
    "N=16, 40x40, full obs": fleet(16, 40, 1.6, "full"),
}


def time_parallel(kwargs: dict, steps: int, seed: int = 0) -> tuple[float, float, float]:
    """(env steps per wall second, per CPU second of this process, mean active requests) over
    ``steps`` env steps, resets included. CPU time is what the env costs when other work shares
    the cores; wall time is what a user sees on an idle machine."""
    env = shuttle_v0.parallel_env(**kwargs)
    rng = np.random.default_rng(seed)
    n_actions = env.config.n_actions
    n = env.config.n_shuttles
    actions_pool = rng.integers(n_actions, size=(steps, n)).tolist()
    agents = env.possible_agents
    env.reset(seed=seed)
    active = 0
    start, cpu_start = time.perf_counter(), time.process_time()
    for k in range(steps):
        if not env.agents:
            env.reset()
        env.step(dict(zip(agents, actions_pool[k])))
        if k % 97 == 0:
            world = env.world
            active += len(world.waiting) + sum(len(s.onboard) for s in world.shuttles)
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    return steps / elapsed, steps / cpu, active / (steps / 97)


def time_gym(kwargs: dict, steps: int, seed: int = 0) -> float:
    env = ShuttleGymEnv(**kwargs)
    actions = np.random.default_rng(seed).integers(env.action_space.n, size=steps).tolist()
    env.reset(seed=seed)
    start = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=100_000, help="env steps for the paper preset")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args()
    rows = []
    print(
        f"{'configuration':32} {'env steps/s':>12} {'per CPU-s':>10} {'shuttle-steps/s':>16} {'active req.':>12} "
        f"{'us/(shuttle*req)':>17}"
    )
    for name, kwargs in CONFIGS.items():
        n = kwargs.get("n_shuttles", 1)
        steps = max(2_000, args.steps // n)
        rate, cpu_rate, active = time_parallel(kwargs, steps)
        per_unit = 1e6 / (cpu_rate * n * max(active, 1.0))
        rows.append(
            {
                "config": name,
                "env_steps_per_s": rate,
                "env_steps_per_cpu_s": cpu_rate,
                "shuttle_steps_per_s": rate * n,
                "mean_active_requests": active,
                "cpu_us_per_shuttle_request": per_unit,
            }
        )
        print(f"{name:32} {rate:12,.0f} {cpu_rate:10,.0f} {rate * n:16,.0f} {active:12.1f} {per_unit:17.2f}")
    gym_rate = time_gym(dict(preset="paper"), args.steps)
    rows.append({"config": "paper fixed (Gymnasium view)", "env_steps_per_s": gym_rate})
    print(f"{'paper fixed (Gymnasium view)':32} {gym_rate:12,.0f}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
