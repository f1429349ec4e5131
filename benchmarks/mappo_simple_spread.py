"""Benchmark: the masp MAPPO trainer, unchanged, on PettingZoo's MPE simple_spread_v3 (3 agents, discrete).

Prints the mean return of a uniform random policy and of the trained policy on the same evaluation
episodes, the wall time, and the throughput. Returns are per agent: the sum of an agent's rewards over
the episode, averaged over agents (the trainer's own definition).

    python benchmarks/mappo_simple_spread.py                   # ~5 minutes on 2 CPU cores
    python benchmarks/mappo_simple_spread.py --timesteps 1000000 --log-dir runs/spread
"""

from __future__ import annotations

import argparse
import functools
import json
import time

import numpy as np
from pettingzoo.mpe import simple_spread_v3

from masp.algos.mappo import MAPPO, MAPPOConfig, evaluate_policy
from masp.core.episode import RandomPolicy


def make_env(max_cycles: int) -> simple_spread_v3.parallel_env:
    return simple_spread_v3.parallel_env(N=3, max_cycles=max_cycles, continuous_actions=False)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--timesteps", type=int, default=400_000, help="env steps, summed over env copies")
    parser.add_argument("--n-envs", type=int, default=32)
    parser.add_argument("--max-cycles", type=int, default=25)
    parser.add_argument("--vectorization", choices=["sync", "subproc"], default="sync")
    parser.add_argument("--n-workers", type=int, default=None)
    parser.add_argument("--critic-input", choices=["state", "agent_specific"], default="state")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=200)
    parser.add_argument("--log-dir", default=None, help="TensorBoard directory (default: no logging)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()

    env_fn = functools.partial(make_env, args.max_cycles)
    config = MAPPOConfig(
        total_timesteps=args.timesteps,
        n_envs=args.n_envs,
        n_steps=args.max_cycles,  # one full episode per env copy per update
        vectorization=args.vectorization,
        n_workers=args.n_workers,
        critic_input=args.critic_input,
        seed=args.seed,
        log_dir=args.log_dir,
        progress_bar=not args.no_progress,
    )
    trainer = MAPPO(env_fn, config)
    eval_seed = 10_000 + args.seed  # evaluation episodes differ from the training seeds
    random_return = evaluate_policy(env_fn, RandomPolicy(), args.eval_episodes, seed=eval_seed)

    start = time.perf_counter()
    history = trainer.train()
    wall = time.perf_counter() - start
    trainer.close()

    greedy_return = evaluate_policy(env_fn, trainer.policy(deterministic=True), args.eval_episodes, seed=eval_seed)
    sampled_return = evaluate_policy(env_fn, trainer.policy(deterministic=False), args.eval_episodes, seed=eval_seed)
    samples = trainer.global_step * trainer.spec.n_agents
    train_returns = [h["episode/return"] for h in history if "episode/return" in h]
    results = {
        "env": f"simple_spread_v3(N=3, max_cycles={args.max_cycles}, discrete)",
        "timesteps": trainer.global_step,
        "updates": trainer.n_updates,
        "n_envs": args.n_envs,
        "vectorization": args.vectorization,
        "random_mean_return": round(random_return, 2),
        "trained_mean_return_greedy": round(greedy_return, 2),
        "trained_mean_return_sampled": round(sampled_return, 2),
        "first_10_updates_train_return": round(float(np.mean(train_returns[:10])), 2),
        "last_10_updates_train_return": round(float(np.mean(train_returns[-10:])), 2),
        "wall_time_s": round(wall, 1),
        # Rollout collection only (policy inference + env stepping), averaged over updates.
        "env_steps_per_s": round(float(np.mean([h["charts/env_steps_per_s"] for h in history])), 1),
        # End to end: agent-steps collected and trained on per second of train() wall time.
        "training_samples_per_s": round(samples / wall, 1),
        "eval_episodes": args.eval_episodes,
    }
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
