"""RLlib's multi-agent PPO against masp's MAPPO on the N = 4 fleet: the same env steps from scratch, W+IV
on the same seeded episodes, and training throughput, RLlib at 1 and 2 env runners.

Both train on the env of configs/rllib_n4.yaml (the fleet_n4 task): RLlib with that config's PPO settings,
MAPPO with those of configs/mappo_n4_scratch.yaml (the same batch, minibatches, epochs, learning rate,
clip, entropy and network widths), each for ``--env-steps``. masp's evaluator then plays every trained
policy (greedy), and the dispatcher as a reference, on the same ``--episodes`` seeded episodes. Throughput
is env steps (one step moves all 4 shuttles: 4 samples) per second of training, sampling and updates
together; RLlib's excludes starting Ray and building its actors, given apart. ``rllib_RxE`` is RLlib with R
env runners of E env copies each.

Needs the rllib extra (pip install 'masp[rllib]'):

    python benchmarks/rllib_vs_mappo.py                         # 4 to 8 minutes on 2 CPU cores
    python benchmarks/rllib_vs_mappo.py --env-steps 100000 --episodes 200
    python benchmarks/rllib_vs_mappo.py --runners 2 --train-seeds 0,1,2 --set vf_clip=10   # RLlib's own default
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import time
from pathlib import Path

from masp.algos.mappo.fleet import train_mappo
from masp.algos.rllib.config import RLlibConfig
from masp.algos.rllib.trainer import train_rllib
from masp.core.validation import build_section
from masp.core.yaml_config import load_yaml, parse_yaml
from masp.envs.shuttle.config import build_config
from masp.eval import episodes_from_seeds, evaluate, write_report
from masp.eval.report import markdown_table, results_table

ROOT = Path(__file__).resolve().parents[1]


def run_mappo(env: dict, env_steps: int, seed: int, out: Path) -> dict:
    """MAPPO from scratch with configs/mappo_n4_scratch.yaml's settings and training seed ``seed``, on ``env``."""
    settings = {**load_yaml(ROOT / "configs" / "mappo_n4_scratch.yaml")["mappo"], "total_timesteps": env_steps}
    settings["seed"] = seed
    start = time.perf_counter()
    final = train_mappo({"env": env, "mappo": {**settings, "checkpoint_every": 0}}, out, None, progress=False)
    wall = time.perf_counter() - start
    # each update's seconds (rollout and learning) from its samples and samples/s; a sample is a shuttle's step
    records, shuttles = curves(out / "mappo_curves.csv"), build_config(**env).n_shuttles
    steps = [b["global_step"] - a["global_step"] for a, b in zip([{"global_step": 0}, *records], records)]
    seconds = sum(n * shuttles / r["charts/samples_per_s"] for n, r in zip(steps, records))
    return {"method": f"mappo:{final}", "wall_s": wall, "train_s": seconds, "env_steps": records[-1]["global_step"]}


def run_rllib(env: dict, settings: dict, env_runners: int, env_steps: int, seed: int, out: Path) -> dict:
    """RLlib PPO with ``settings`` (configs/rllib_n4.yaml's), ``env_runners`` env runners and seed ``seed``."""
    values = {**settings, "total_timesteps": env_steps, "num_env_runners": env_runners, "checkpoint_every": 0}
    values["seed"] = seed
    start = time.perf_counter()
    final = train_rllib(build_section(RLlibConfig, values, "rllib"), env, out, None, progress=False, address=None)
    wall = time.perf_counter() - start
    records = curves(out / "rllib_curves.csv")
    seconds = sum(r["iteration_s"] for r in records)
    return {"method": f"rllib:{final}", "wall_s": wall, "train_s": seconds, "env_steps": records[-1]["env_steps"]}


def curves(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return [{k: float(v) for k, v in row.items() if v != ""} for row in csv.DictReader(handle)]


def throughput_table(runs: dict, shuttles: int) -> str:
    lines = [
        "| method | env steps | wall s | training s | env steps/s | shuttle samples/s |",
        "|---|---|---|---|---|---|",
    ]
    for label, run in runs.items():
        rate = run["env_steps"] / run["train_s"]
        lines.append(
            f"| {label} | {run['env_steps']:.0f} | {run['wall_s']:.0f} | {run['train_s']:.0f} | {rate:.0f} "
            f"| {rate * shuttles:.0f} |"
        )
    return "\n".join(lines)


def overrides(parser: argparse.ArgumentParser, pairs: list[str]) -> dict:
    """``FIELD=VALUE`` pairs as rllib settings, each value read as a config's YAML (numbers, lists, booleans)."""
    values = {}
    for pair in pairs:
        field, equals, value = pair.partition("=")
        if not equals or not field:
            parser.error(f"--set {pair!r}: expected FIELD=VALUE")
        values[field] = parse_yaml(value)  # the configs' own reader: 1e6 is a float
    return values


def integers(parser: argparse.ArgumentParser, option: str, text: str) -> list[int]:
    """A comma-separated list of integers, or a one-line refusal naming ``option``."""
    try:
        return [int(item) for item in text.split(",")]
    except ValueError:
        parser.error(f"{option} {text!r}: expected integers separated by commas")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env-steps", type=int, default=50_000, help="env steps each method trains for")
    parser.add_argument("--episodes", type=int, default=100, help="seeded evaluation episodes")
    parser.add_argument("--seed", type=int, default=0, help="episode i uses seed SEED + i")
    parser.add_argument("--envs-per-runner", type=int, help="env copies per RLlib env runner (default: the config's)")
    parser.add_argument(
        "--train-seeds", default="0", help="training seeds, one run of each method per seed (default 0)"
    )
    parser.add_argument("--runners", default="1,2", help="RLlib's env runner counts, one run each (default 1,2)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="an rllib field over the config's (YAML value), e.g. --set vf_clip=1e6; repeat for more",
    )
    parser.add_argument("--out", default="results/rllib_vs_mappo", help="runs and the evaluation report")
    args = parser.parse_args()
    out = Path(args.out)
    rllib_yaml = load_yaml(ROOT / "configs" / "rllib_n4.yaml")
    env, settings = rllib_yaml["env"], {**rllib_yaml["rllib"], **overrides(parser, args.set)}
    if args.envs_per_runner is not None:
        settings = {**settings, "num_envs_per_env_runner": args.envs_per_runner}
    seeds = integers(parser, "--train-seeds", args.train_seeds)
    runner_counts = integers(parser, "--runners", args.runners)
    for seed, runners in itertools.product(seeds, runner_counts):  # a bad --set, seed or count fails here, first
        try:
            build_section(RLlibConfig, {**settings, "seed": seed, "num_env_runners": runners}, "rllib")
        except ValueError as error:
            parser.error(str(error))
    copies = settings.get("num_envs_per_env_runner", 1)
    runs = {}
    for seed in seeds:
        runs[f"mappo_s{seed}"] = run_mappo(env, args.env_steps, seed, out / f"mappo_s{seed}")
        for runners in runner_counts:
            label = f"rllib_{runners}x{copies}_s{seed}"  # env runners x env copies in each, training seed
            runs[label] = run_rllib(env, settings, runners, args.env_steps, seed, out / label)
    methods = [f"{label}={run['method']}" for label, run in runs.items()] + ["dispatch"]
    rows = evaluate(methods, env, episodes_from_seeds(args.episodes, args.seed), progress=False)
    summary = write_report(rows, out / "eval", baseline="dispatch")["methods"]
    shuttles = build_config(**env).n_shuttles
    print(f"Training, {args.env_steps} env steps each:\n\n{throughput_table(runs, shuttles)}\n")
    table = markdown_table(results_table(summary))
    print(f"Greedy policies on {args.episodes} seeded episodes (seeds {args.seed}...):\n\n{table}\n")
    print(f"Over the training seeds:\n\n{seeds_table(summary)}")
    (out / "throughput.json").write_text(json.dumps(runs, indent=2))


def seeds_table(summary: dict) -> str:
    """Each method's W+IV and served share, averaged over its training seeds (``label_s<seed>`` runs)."""
    lines = ["| method | training seeds | W+IV, mean | W+IV, each seed | served %, mean |", "|---|---|---|---|---|"]
    by_method: dict[str, list[dict]] = {}
    for label, figures in summary.items():
        by_method.setdefault(label.rsplit("_s", 1)[0] if "_s" in label else label, []).append(figures)
    for method, runs in by_method.items():
        service = [run["mean_service"]["mean"] for run in runs]
        served = [100 * run["served"] / run["requests"] for run in runs]
        each = ", ".join(f"{value:.2f}" for value in service)
        lines.append(
            f"| {method} | {len(runs)} | {sum(service) / len(runs):.2f} | {each} | {sum(served) / len(runs):.1f} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    main()
