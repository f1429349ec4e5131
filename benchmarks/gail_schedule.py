"""Wall time of the paper's GAIL -> PPO schedule (Table 1, 1.6M steps) on this machine, and what it learns.

By default every stage runs a fraction of its steps (at least one round of n_steps x n_envs) and the
full schedule's time is extrapolated from the measured GAIL and PPO rates; ``--full`` runs all of it.
Prints, per stage, the wall time, steps/s and the share spent inside the env (the rest is the learner:
policy forward passes, discriminator rewards, PPO and discriminator updates, logging), the raw env
speed, and the trained policy's mean W+IV on seeded episodes next to the expert's.

    python benchmarks/gail_schedule.py [--config configs/paper.yaml] [--fraction 0.05 | --full]
                                       [--episodes 50] [--run-dir results/gail_schedule] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import math
import pstats
import shutil
import time
from pathlib import Path

import numpy as np

from masp.algos.gail import demonstrations as demos
from masp.algos.gail.config import TrainConfig
from masp.algos.gail.demonstrations import summarize
from masp.algos.gail.training import train
from masp.algos.sb3.policy import LearnedPolicy
from masp.envs import ShuttleGymEnv


def env_steps_per_second(env_kwargs: dict, steps: int = 20_000) -> float:
    """Raw ShuttleGymEnv speed with uniform random actions, resets included."""
    env = ShuttleGymEnv(**env_kwargs)
    rng = np.random.default_rng(0)
    actions = rng.integers(env.action_space.n, size=steps)
    env.reset(seed=0)
    start = time.perf_counter()
    for i, action in enumerate(actions):
        _, _, terminated, truncated, _ = env.step(int(action))
        if terminated or truncated:
            env.reset(seed=i)
    return steps / (time.perf_counter() - start)


def scaled(config: TrainConfig, fraction: float, episodes: int) -> TrainConfig:
    data = config.as_dict(for_json=True, exclude={"stage_defaults"})
    for stage in data["stages"]:
        per_round = stage["n_steps"] * config.n_envs
        stage["timesteps"] = max(per_round, int(stage["timesteps"] * fraction))
    data["eval"]["n_episodes"] = episodes
    return TrainConfig.from_dict(data)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="configs/paper.yaml")
    parser.add_argument("--fraction", type=float, default=0.05, help="share of each stage's steps to run")
    parser.add_argument("--full", action="store_true", help="run the whole schedule")
    parser.add_argument("--episodes", type=int, default=50, help="evaluation episodes (seeded)")
    parser.add_argument("--run-dir", default="results/gail_schedule")
    parser.add_argument("--profile", action="store_true", help="cProfile the run, print the top functions")
    args = parser.parse_args()

    full_config = TrainConfig.from_yaml(args.config)
    config = scaled(full_config, 1.0 if args.full else args.fraction, args.episodes)
    run_dir = Path(args.run_dir)
    if run_dir.exists():
        shutil.rmtree(run_dir)  # a benchmark directory, rewritten on every run

    print(
        f"config {args.config}: {sum(s.timesteps for s in full_config.stages):,} steps in "
        f"{len(full_config.stages)} stages; running {sum(s.timesteps for s in config.stages):,} "
        f"(before rounding to whole rounds), {config.n_envs} envs"
    )
    print(f"raw env speed (random actions, one process): {env_steps_per_second(config.env):,.0f} steps/s")

    profiler = cProfile.Profile() if args.profile else None
    start = time.perf_counter()
    if profiler:
        profiler.enable()
    final = train(config, run_dir, progress=False)
    if profiler:
        profiler.disable()
    total_wall = time.perf_counter() - start

    stages = json.loads((run_dir / "progress.json").read_text())["stages"]
    print(f"\n{'stage':<14}{'steps':>9}{'wall s':>9}{'steps/s':>9}{'env share':>11}")
    rate: dict[str, list[float]] = {"gail": [0, 0], "ppo": [0, 0]}
    for s in stages:
        print(
            f"{s['checkpoint'][:-4]:<14}{s['timesteps']:>9,}{s['wall_s']:>9.1f}"
            f"{s['timesteps'] / s['wall_s']:>9,.0f}{s['env_s'] / s['wall_s']:>11.1%}"
        )
        rate[s["algo"]][0] += s["timesteps"]
        rate[s["algo"]][1] += s["wall_s"]
    env_s, stage_s = sum(s["env_s"] for s in stages), sum(s["wall_s"] for s in stages)
    print(
        f"training {stage_s:.1f} s, of which env {env_s:.1f} s ({env_s / stage_s:.1%}), learner and "
        f"overhead {stage_s - env_s:.1f} s; whole script incl. recording and evaluation {total_wall:.1f} s"
    )
    if not args.full:
        estimate = sum(
            math.ceil(s.timesteps / (s.n_steps * full_config.n_envs))
            * s.n_steps
            * full_config.n_envs
            * rate[s.algo][1]
            / rate[s.algo][0]
            for s in full_config.stages
        )
        gail_rate, ppo_rate = (rate[a][0] / rate[a][1] for a in ("gail", "ppo"))
        print(
            f"extrapolated full schedule: {estimate / 60:.1f} min "
            f"(GAIL {gail_rate:,.0f} steps/s, PPO {ppo_rate:,.0f} steps/s)"
        )

    evaluation = json.loads((run_dir / "eval.json").read_text())
    stochastic = summarize(
        demos.rollout_policy(
            config.env, LearnedPolicy.load(final, deterministic=False), args.episodes, config.eval.seed
        )
    )

    def line(name: str, m: dict) -> str:
        return (
            f"{name:<26} W+IV {m['mean_service']:6.2f}  W {m['mean_wait']:6.2f}"
            f"  IV {m['mean_in_vehicle']:6.2f}  served {m['served']:.2f}/6"
            f"  all served {m['all_served_share']:.0%}  length {m['episode_length']:.0f}"
        )

    print(f"\n{args.episodes} episodes, seeds {config.eval.seed}..; W+IV = mean per served passenger")
    print(line("policy (deterministic)", evaluation["policy"]))
    print(line("policy (stochastic)", stochastic))
    if "expert" in evaluation:
        print(line(f"expert ({evaluation['expert']['name']})", evaluation["expert"]))
    if profiler:
        print()
        pstats.Stats(profiler).sort_stats("cumulative").print_stats(20)


if __name__ == "__main__":
    main()
