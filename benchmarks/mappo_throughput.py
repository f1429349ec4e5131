"""Samples per second of a full MAPPO update (rollout + PPO epochs) on fleet_n4, the rollout on the batched array
face (``mappo.env_backend: core``) beside today's per-object copies (``objects``), at several numbers of copies B.

Both run configs/mappo_n4.yaml's hyper-parameters (networks, epochs, mini-batches, the cloning loss on a small
stand-in data set; torch on ``--torch-threads`` threads, 1 by default) with ``n_envs = B`` and ``--n-steps`` steps
per copy, so an update trains on B * n_steps * 4 samples; one untimed update first (env construction, torch
warm-up), then ``--updates`` timed ones, read from the trainer's own timing records. The two backends alternate
at each B in the same run, so the ratio compares like with like on this machine; with the same seeds they compute
the same update (tests/test_mappo_batched.py).

    python benchmarks/mappo_throughput.py                        # B = 64, 256, 1024; ~5 minutes on 2 cores
    python benchmarks/mappo_throughput.py --copies 8,64 --n-steps 125 --updates 3
"""

from __future__ import annotations

import argparse

import numpy as np

from masp.algos.cloning.recording import record_fleet
from masp.algos.mappo import MAPPO, MAPPOConfig
from masp.algos.mappo.batched import fleet_batched_factory
from masp.algos.mappo.fleet import shuttle_env_factory
from masp.core.validation import build_section
from masp.core.yaml_config import load_yaml

RECIPE = "configs/mappo_n4.yaml"


def measure(data: dict, backend: str, copies: int, args: argparse.Namespace, demonstrations: dict) -> dict:
    """The samples of one update, its mean wall seconds and samples per second over ``args.updates`` timed updates, and
    the rollout's share of its time."""
    values = {
        **data["mappo"],
        "n_envs": copies,
        "n_steps": args.n_steps,
        "env_backend": backend,
        "torch_threads": args.torch_threads,
        "critic_warmup_updates": 0,  # the actor's update too, as in most of the recipe's updates
        "progress_bar": False,
        "checkpoint_every": 0,
    }
    config = build_section(MAPPOConfig, values, "mappo")
    trainer = MAPPO(shuttle_env_factory(data["env"]), config, fleet_batched_factory(data["env"], backend))
    trainer.clone(demonstrations["obs"], demonstrations["masks"], demonstrations["actions"], 0, 1, 1.0)
    history = trainer.train(total_timesteps=(args.updates + 1) * trainer.steps_per_update)[1:]
    trainer.close()
    samples = trainer.steps_per_update * trainer.spec.n_agents
    seconds = np.mean([samples / h["charts/samples_per_s"] for h in history])
    rollout = np.mean([trainer.steps_per_update / h["charts/env_steps_per_s"] for h in history])
    return {
        "samples": samples,
        "seconds": float(seconds),
        "samples_per_s": samples / float(seconds),
        "rollout_share": float(rollout / seconds),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--copies", default="64,256,1024", help="numbers of env copies B, comma-separated")
    parser.add_argument("--n-steps", type=int, default=25, help="steps per copy in one update's rollout")
    parser.add_argument("--updates", type=int, default=2, help="timed updates per backend and B")
    parser.add_argument(
        "--torch-threads", type=int, default=1, help="the recipe's 2 stall when another process holds a core"
    )
    args = parser.parse_args()
    data = load_yaml(RECIPE)
    demonstrations = record_fleet(data["env"], "nearest", 2, seed=0)  # the cloning loss's batches only
    print(f"{RECIPE}, {args.n_steps} steps per copy per update, {args.updates} timed updates each, ", end="")
    print(f"torch on {args.torch_threads} thread(s)")
    print(
        "| B | samples/update | objects s/update | core s/update | objects samples/s | core samples/s | ratio |"
        " rollout share (objects, core) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for copies in (int(b) for b in args.copies.split(",")):
        objects, core = (measure(data, backend, copies, args, demonstrations) for backend in ("objects", "core"))
        print(
            f"| {copies} | {objects['samples']:,} | {objects['seconds']:.2f} | {core['seconds']:.2f} | "
            f"{objects['samples_per_s']:,.0f} | {core['samples_per_s']:,.0f} | "
            f"{core['samples_per_s'] / objects['samples_per_s']:.2f}x | "
            f"{objects['rollout_share']:.0%}, {core['rollout_share']:.0%} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
