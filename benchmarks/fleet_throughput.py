"""Throughput of MAPPO on the fleet configs: env steps/s, training samples/s, and where the time goes.

For each of configs/mappo_n{2,4,8}.yaml it runs a few MAPPO updates (the config's hyper-parameters,
``--updates`` of them) and reads the trainer's own timing records, then steps the same env with
random allowed actions for as many steps to time the env alone. An update's time splits into

  * env: stepping the env copies (the random-action timing, scaled to the rollout's steps),
  * rollout overhead: policy and critic inference, observation reading and buffers (the rest of the
    rollout phase),
  * learner: the PPO epochs.

    python benchmarks/fleet_throughput.py                 # ~1-2 minutes on 2 CPU cores
    python benchmarks/fleet_throughput.py --updates 5 --fleets 4
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from masp.algos.cloning.recording import record_fleet
from masp.algos.mappo import MAPPO, MAPPOConfig
from masp.algos.mappo.fleet import shuttle_env_factory
from masp.core.validation import build_section
from masp.core.yaml_config import load_yaml


def env_only_seconds(env_fn, n_steps: int, seed: int = 0) -> float:
    """Seconds to play ``n_steps`` env steps with uniformly random allowed actions (auto-reset)."""
    env = env_fn()
    rng = np.random.default_rng(seed)
    observations, _ = env.reset(seed=seed)
    start = time.perf_counter()
    for _ in range(n_steps):
        actions = {a: int(rng.choice(np.flatnonzero(o["action_mask"]))) for a, o in observations.items()}
        observations, _, terms, truncs, _ = env.step(actions)
        if any(terms.values()) or any(truncs.values()):
            observations, _ = env.reset()
    return time.perf_counter() - start


def measure(config_path: str, updates: int) -> dict:
    data = load_yaml(config_path)
    env_fn = shuttle_env_factory(data["env"])
    config = build_section(
        MAPPOConfig, {**data.get("mappo", {}), "progress_bar": False, "checkpoint_every": 0}, "mappo"
    )
    trainer = MAPPO(env_fn, config)
    if config.bc_coef:  # the cloning loss needs demonstrations; it samples a batch of them, whatever their number
        data_set = record_fleet(data["env"], "nearest", 2, seed=0)
        trainer.clone(data_set["obs"], data_set["masks"], data_set["actions"], 0, 1, 1.0)
    steps_per_update = trainer.steps_per_update
    # One extra update first: it pays for env construction and torch warm-up, which a long run amortises.
    history = trainer.train(total_timesteps=(updates + 1) * steps_per_update)[1:]
    trainer.close()
    samples = steps_per_update * trainer.spec.n_agents
    rollout = np.mean([steps_per_update / h["charts/env_steps_per_s"] for h in history])
    total = np.mean([samples / h["charts/samples_per_s"] for h in history])
    env = env_only_seconds(env_fn, steps_per_update)
    return {
        "config": config_path,
        "shuttles": trainer.spec.n_agents,
        "steps/update": steps_per_update,
        "env steps/s (env alone)": steps_per_update / env,
        "env steps/s (rollout)": steps_per_update / rollout,
        "samples/s (training)": samples / total,
        "env %": 100 * env / total,
        "rollout overhead %": 100 * (rollout - env) / total,
        "learner %": 100 * (total - rollout) / total,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fleets", type=int, nargs="+", default=[2, 4, 8])
    parser.add_argument("--updates", type=int, default=3, help="timed MAPPO updates per fleet size")
    args = parser.parse_args()
    rows = [measure(f"configs/mappo_n{n}.yaml", args.updates) for n in args.fleets]
    keys = list(rows[0])
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for row in rows:
        print("| " + " | ".join(f"{v:.0f}" if isinstance(v, float) else str(v) for v in row.values()) + " |")


if __name__ == "__main__":
    main()
