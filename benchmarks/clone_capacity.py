"""How well clones of different actor sizes fit a saved MAPPO cloning data set, on steps they were not fitted on.

    python benchmarks/clone_capacity.py --config configs/mappo_n4.yaml --sizes 256,256 512,512,512

Reads ``runs/<config stem>/pretrain_data.npz`` (written by ``masp train`` with a ``pretrain:`` section),
fits each size for ``--epochs`` on the first ``--train-steps`` joint steps (the config's batch size, rate,
annealing and other actor settings) and prints the share of the expert's actions each clone matches on those
steps and on the next ``--held-out-steps`` (later episodes of the same recording). Same seed, same data: same numbers.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from masp.algos.mappo import MAPPO, MAPPOConfig
from masp.algos.mappo.fleet import FleetPretrainConfig, shuttle_env_factory
from masp.core.validation import build_section
from masp.core.yaml_config import load_yaml


def sizes_arg(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(size) for size in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"layer sizes are comma-separated integers, got {text!r}") from None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, required=True, help="MAPPO config with a pretrain: section")
    parser.add_argument("--sizes", type=sizes_arg, nargs="+", default=[(256, 256), (512, 512, 512)])
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--train-steps", type=int, default=400_000, help="joint steps fitted on")
    parser.add_argument("--held-out-steps", type=int, default=50_000, help="joint steps after them, scored only")
    args = parser.parse_args()

    config = load_yaml(args.config)
    if not config.get("pretrain"):
        raise SystemExit(f"{args.config} has no pretrain: section, so no cloning data set")
    path = Path("runs") / args.config.stem / "pretrain_data.npz"
    if not path.exists():
        raise SystemExit(f"{path} does not exist: train first (`masp train --config {args.config}`)")
    with np.load(path) as saved:
        data = {key: saved[key] for key in ("obs", "masks", "actions")}
    end = args.train_steps + args.held_out_steps
    if end > len(data["actions"]):
        raise SystemExit(f"{path} holds {len(data['actions'])} joint steps; asked for {end}")
    fit = {key: value[: args.train_steps] for key, value in data.items()}
    held_out = {key: value[args.train_steps : end] for key, value in data.items()}
    pretrain = build_section(FleetPretrainConfig, config["pretrain"], "pretrain")

    print(f"{path}: fit on {args.train_steps} joint steps, scored on the next {args.held_out_steps}")
    print("| actor | fitted agreement | held-out agreement | seconds |\n|---|---|---|---|")
    for sizes in args.sizes:
        start = time.perf_counter()
        actor = {
            **config.get("mappo", {}),
            "n_envs": 1,
            "hidden_sizes": sizes,
            "progress_bar": False,
            "checkpoint_every": 0,
        }
        trainer = MAPPO(shuttle_env_factory(config["env"]), build_section(MAPPOConfig, actor, "mappo"))
        try:
            fitted = trainer.clone(
                fit["obs"],
                fit["masks"],
                fit["actions"],
                args.epochs,
                pretrain.batch_size,
                pretrain.learning_rate,
                pretrain.anneal_lr,
            )
            scored = trainer.agreement(held_out["obs"], held_out["masks"], held_out["actions"])
        finally:
            trainer.close()
        print(f"| {list(sizes)} | {fitted:.4f} | {scored:.4f} | {time.perf_counter() - start:.0f} |", flush=True)


if __name__ == "__main__":
    main()
