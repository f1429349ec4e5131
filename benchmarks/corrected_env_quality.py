"""Quality of the GAIL -> PPO policy in the corrected env, against the planners and the exact bound.

Trains with a config (or loads a trained model), then plays the learned policy, the online
nearest-neighbour heuristic, the cheapest-insertion dispatcher, rolling-horizon exact re-optimization
and the perfect-information exact bound on the same seeded demands (common random numbers), and
prints mean W, IV, W+IV, end time, served share and each method's gap to the bound. Writes the full
report (per-episode CSV, summary JSON, tables, figures) with ``masp.eval.write_report``.

    python benchmarks/corrected_env_quality.py [--config configs/corrected_full.yaml]
        [--run-dir runs/corrected_full] [--model runs/corrected_full/ppo_final.zip]
        [--episodes 1000] [--seed 1000000] [--results results/corrected_full] [--workers 1]

With ``--model`` nothing is trained (the config still gives the env the policy was trained in). All
methods are evaluated in the config's env (``reward`` does not change the demand or the metrics);
the planners drive with guidance off, as ``masp.eval`` runs them by default.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from masp.algos.gail.config import TrainConfig
from masp.algos.gail.training import train
from masp.eval import episodes_from_seeds, evaluate, write_report
from masp.eval.report import results_table

PLANNERS = ("nearest", "dispatch", "reinsert", "rolling_exact")
BOUND = "exact_bound"


def table(summary: dict) -> pd.DataFrame:
    """The evaluator's per-method means (with 95% CIs) and each method's mean gap to the bound on W+IV,
    paired per episode (absolute and as the paper's % difference)."""
    result = results_table(summary["methods"])
    paired = summary["paired"]
    result["gap to bound"] = [paired[m]["mean_service"]["mean_diff"] if m in paired else 0.0 for m in result["method"]]
    result["gap %"] = [
        100 * paired[m]["mean_service"]["pct_diff"]["mean"] if m in paired else 0.0 for m in result["method"]
    ]
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="configs/corrected_full.yaml")
    parser.add_argument("--run-dir", default="runs/corrected_full", help="where to train (ignored with --model)")
    parser.add_argument("--model", default=None, help="a trained ppo_final.zip: skip training")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=1_000_000, help="seed of the first evaluation episode")
    parser.add_argument("--results", default="results/corrected_full")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--label", default="learned", help="the learned policy's name in the tables")
    args = parser.parse_args()

    config = TrainConfig.from_yaml(args.config)
    train_wall = None
    if args.model is None:
        start = time.perf_counter()
        model = train(config, args.run_dir, progress=False)
        train_wall = time.perf_counter() - start
        print(f"trained {args.config} ({len(config.stages)} stages) in {train_wall / 60:.1f} min -> {model}")
    else:
        model = Path(args.model)

    methods = [f"{args.label}=policy:{model}", *PLANNERS, BOUND]
    episodes = episodes_from_seeds(args.episodes, base_seed=args.seed)
    start = time.perf_counter()
    rows = evaluate(methods, config.env, episodes, workers=args.workers, progress=False)
    eval_wall = time.perf_counter() - start

    meta = {
        "config": args.config,
        "model": str(model),
        "episodes": args.episodes,
        "seed": args.seed,
        "train_wall_s": train_wall,
        "eval_wall_s": eval_wall,
        "env": config.env,
    }
    out = Path(args.results)
    result = table(write_report(rows, out, baseline=BOUND, subject=args.label, meta=meta))
    with pd.option_context("display.float_format", "{:.2f}".format, "display.width", 160):
        print(
            f"\n{args.episodes} episodes, seeds {args.seed}..{args.seed + args.episodes - 1} "
            f"(same demand for every method); evaluation {eval_wall:.0f} s"
        )
        print(result.to_string(index=False))
    learned = result.set_index("method").loc[args.label]
    nearest = result.set_index("method").loc["nearest"]
    print(
        f"\n{args.label} - nearest: {learned['W+IV'] - nearest['W+IV']:+.2f} W+IV; "
        f"{args.label} - bound: {learned['gap to bound']:+.2f} ({learned['gap %']:+.1f}%)"
    )
    result.to_csv(out / "quality.csv", index=False)
    (out / "quality.json").write_text(
        json.dumps({"meta": meta, "table": result.replace({np.nan: None}).to_dict(orient="records")}, indent=2)
    )
    print(f"report written to {out}/")


if __name__ == "__main__":
    main()
