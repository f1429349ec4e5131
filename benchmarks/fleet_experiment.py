"""Multi-shuttle experiment: MAPPO (centralized critic) vs IPPO vs routing baselines on one fleet config.

Trains (``--train``) or loads MAPPO and IPPO, then plays every method on the same seeded episodes
(common random numbers) and writes the evaluator's report plus a fleet table:

    python benchmarks/fleet_experiment.py --config configs/mappo_n4.yaml --train
    python benchmarks/fleet_experiment.py --config configs/mappo_n4.yaml --episodes 200   # reuse runs/
    python benchmarks/fleet_experiment.py --config configs/mappo_n4.yaml --reuse   # re-tabulate results/
    python benchmarks/fleet_experiment.py --config configs/mappo_n4.yaml --episodes 1000 --baselines dispatch

MAPPO comes from ``runs/<config stem>/mappo_final.pt`` and IPPO from ``runs/<ippo stem>/ippo_final.zip``
(the IPPO config defaults to the MAPPO one with ``mappo`` -> ``ippo`` in its name; it must define the
same env). Methods: mappo, ippo, dispatch (cheapest insertion), reinsert and reinsert_6 (cheapest
insertion of every open request at every step, in one order or the best of 6), rolling_ortools
(re-plans with OR-Tools at each new request; skipped with a note if it fails), offline_darp
(perfect-information OR-Tools, minimum distance, as the paper scores its DARP) and nearest
(``--baselines`` picks some of them: the OR-Tools ones take most of the time). Learned policies act
greedily (argmax).

W+IV and its parts are means over *served* passengers, so a policy that leaves passengers behind at the
time limit can look fast: read them with the served rate and the unserved count next to them.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import time
from pathlib import Path

import pandas as pd

from masp.core.yaml_config import load_yaml
from masp.envs.shuttle import build_config
from masp.eval import MethodSpec, episodes_from_seeds, evaluate, write_report
from masp.eval.report import markdown_table
from masp.eval.stats import compare
from masp.train import train_from_yaml

BASELINES = ("dispatch", "reinsert", "reinsert_6", "offline_darp", "nearest", "rolling_ortools")
EVAL_BASE_SEED = 100_000  # far from the trainers' seeds (0 .. n_envs), so evaluation demand is unseen


def ippo_config_for(config: Path) -> Path:
    return config.with_name(config.name.replace("mappo", "ippo"))


def train_or_locate(config: Path, artefact: str, train: bool) -> tuple[Path, float | None]:
    """The trained model of ``config`` (training it first with ``train``), and the training wall time."""
    run_dir = Path("runs") / config.stem
    path = run_dir / artefact
    if train:
        start = time.perf_counter()
        train_from_yaml(config, run_dir, progress=True)
        return path, time.perf_counter() - start
    if not path.exists():
        raise SystemExit(f"{path} does not exist: train it with --train (or `masp train --config {config}`)")
    return path, None


REWARD_OPTIONS = ("reward", "reward_sharing", "service_reward_scale")


def without_reward(env_kwargs: dict) -> dict:
    """The env options that shape episodes and metrics: learners may train on different rewards."""
    return {k: v for k, v in env_kwargs.items() if k not in REWARD_OPTIONS}


def probe(spec: MethodSpec, env_kwargs: dict, seed: int) -> str | None:
    """Play one episode; the error text if the method cannot run on this env, else None."""
    try:
        evaluate([spec], env_kwargs, episodes_from_seeds(1, seed), progress=False)
    except Exception as exc:  # any failure means: leave this method out, and say why
        return f"{type(exc).__name__}: {exc}"
    return None


def fleet_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per method: fleet W, IV, W+IV, served rate, unserved per episode, distance per served
    passenger and mean occupancy (onboard passengers per shuttle per step; online methods only)."""
    rows = []
    for method, g in df.groupby("method", sort=False):
        served, requests = g["served"].sum(), g["requests"].sum()
        rows.append(
            {
                "method": method,
                "W": g["mean_wait"].mean(),
                "IV": g["mean_in_vehicle"].mean(),
                "W+IV": g["mean_service"].mean(),
                "served %": 100 * served / requests,
                "unserved/ep": (requests - served) / len(g),
                "distance/pax": g["distance"].sum() / served if served else math.nan,
                "occupancy": g["mean_occupancy"].mean() if "mean_occupancy" in g else math.nan,
                "episodes": len(g),
            }
        )
    return pd.DataFrame(rows)


def paired_line(df: pd.DataFrame, method: str, reference: str) -> str:
    """``method`` against ``reference`` on W+IV, episode by episode: mean difference with its 95% CI, the
    gap of the means in %, the Wilcoxon signed-rank p and the share of episodes the method does better."""
    result = compare(df[df["method"].isin([method, reference])], reference, metrics=("mean_service",))
    entry = result[method]["mean_service"]
    low, high = entry["diff_ci95"]
    means = df.groupby("method")["mean_service"].mean()
    return (
        f"{method} - {reference} on W+IV: {entry['mean_diff']:+.2f} (95% CI {low:+.2f} .. {high:+.2f}; "
        f"{100 * (means[method] / means[reference] - 1):+.1f}% of the mean), "
        f"Wilcoxon p = {entry['wilcoxon_p']:.2g}, better in {100 * entry['win_rate']:.0f}% of episodes"
    )


def play(args: argparse.Namespace, config: dict, out: Path) -> tuple[list[dict], list[str]]:
    """Train or load MAPPO and IPPO, play every method on the same seeded episodes and write the
    evaluator's report to ``out``; returns the per-episode rows and notes on left-out methods."""
    env_kwargs = config["env"]
    ippo_config = args.ippo_config or ippo_config_for(args.config)
    notes = []
    mappo_path, mappo_wall = train_or_locate(args.config, "mappo_final.pt", args.train)
    methods = [MethodSpec("mappo", {"path": str(mappo_path)})]
    ippo_wall = None
    if ippo_config.exists():
        if without_reward(load_yaml(ippo_config).get("env", {})) != without_reward(env_kwargs):
            raise SystemExit(f"{ippo_config} defines another env than {args.config}: the comparison needs one env")
        ippo_path, ippo_wall = train_or_locate(ippo_config, "ippo_final.zip", args.train)
        methods.append(MethodSpec("ippo", {"path": str(ippo_path)}))
    else:
        notes.append(f"IPPO skipped: {ippo_config} does not exist")
    for extra in args.also:
        label, _, path = extra.partition("=")
        methods.append(MethodSpec("mappo", {"path": path}, label=label))
    # The OR-Tools methods run under wall-time caps here, as the README's fleet rows were measured: their
    # deterministic step budgets take minutes per fleet episode. The caps make those rows vary a little
    # between runs and machines. offline_darp gets 0.5 s: one solve covers a whole episode.
    offline_cap = {"offline_darp": {"time_limit_s": 0.5}}
    methods += [MethodSpec(name, offline_cap.get(name, {})) for name in args.baselines if name != "rolling_ortools"]
    episodes = episodes_from_seeds(args.episodes, EVAL_BASE_SEED)

    start = time.perf_counter()
    rows = evaluate(methods, env_kwargs, episodes, workers=args.workers)
    if "rolling_ortools" in args.baselines:
        # The rolling planner runs on its own: one solve that finds no route within its time limit (a
        # busy CPU makes that likelier) raises, and must not cost the other methods' results.
        rolling = MethodSpec("rolling_ortools", {"time_limit_s": args.ortools_time_limit})
        failure = probe(rolling, env_kwargs, EVAL_BASE_SEED)
        if failure is None:
            try:
                rows += evaluate([rolling], env_kwargs, episodes, workers=args.workers)
            except Exception as exc:  # the solver's errors arrive re-raised from worker processes
                failure = f"{type(exc).__name__}: {exc}"
        if failure is not None:
            notes.append(f"rolling_ortools left out, it failed: {failure}")
    eval_wall = time.perf_counter() - start
    meta = {
        "config": str(args.config),
        "ippo_config": str(ippo_config),
        "episodes": args.episodes,
        "eval_base_seed": EVAL_BASE_SEED,
        "notes": notes,
        "eval_wall_s": eval_wall,
        "mappo_train_wall_s": mappo_wall,
        "ippo_train_wall_s": ippo_wall,
    }
    write_report(rows, out, baseline="dispatch", subject="mappo", meta=meta)
    curves = mappo_path.parent / "mappo_curves.png"
    if curves.exists():  # masp.train draws them at the end of training
        shutil.copy(curves, out / "mappo_curves.png")
    print(f"evaluation: {eval_wall:.0f} s")
    return rows, notes


def saved_episodes(out: Path) -> tuple[list[dict], list[str]]:
    """The rows and notes of an earlier run's report in ``out``."""
    episodes, summary = out / "episodes.csv", out / "summary.json"
    if not (episodes.exists() and summary.exists()):
        raise SystemExit(f"--reuse needs {episodes} and {summary} from an earlier run")
    return pd.read_csv(episodes).to_dict("records"), json.loads(summary.read_text())["meta"].get("notes", [])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, required=True, help="MAPPO training config (YAML)")
    parser.add_argument("--ippo-config", type=Path, default=None, help="default: the config with mappo -> ippo")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--train", action="store_true", help="train MAPPO and IPPO first (else load runs/)")
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="rebuild the fleet table from <out>/episodes.csv instead of playing the episodes",
    )
    parser.add_argument("--out", type=Path, default=None, help="default: results/fleet_n<N>")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--also",
        action="append",
        default=[],
        metavar="LABEL=PATH",
        help="another MAPPO checkpoint to evaluate alongside (repeatable)",
    )
    parser.add_argument(
        "--baselines",
        nargs="+",
        choices=BASELINES,
        default=list(BASELINES),
        help="the planners to play beside MAPPO and IPPO (default: all; dispatch is the reference)",
    )
    parser.add_argument(
        "--ortools-time-limit",
        type=float,
        default=0.1,
        help="wall-time cap in seconds per rolling_ortools re-plan (one per new request); it binds on fleets, "
        "so these rows vary a little between runs",
    )
    args = parser.parse_args()
    if "dispatch" not in args.baselines:
        parser.error("--baselines must include dispatch: the report compares every method with it")

    config = load_yaml(args.config)
    if config.get("trainer") != "mappo":
        raise SystemExit(f"{args.config} is not a MAPPO config (trainer: {config.get('trainer')!r})")
    n = build_config(**config["env"]).n_shuttles
    out = args.out or Path("results") / f"fleet_n{n}"
    rows, notes = saved_episodes(out) if args.reuse else play(args, config, out)

    df = pd.DataFrame(rows)
    table = fleet_table(df)
    episodes = df["episode"].nunique()
    lines = [
        f"### Fleet of {n}: mean over {episodes} seeded episodes (W, IV, W+IV over served passengers)",
        "",
        markdown_table(table),
        "",
        "Paired per episode (negative: MAPPO is faster):",
        "",
    ]
    lines += [f"- {paired_line(df, 'mappo', ref)}" for ref in table["method"] if ref not in ("mappo", "offline_darp")]
    lines += [f"note: {note}" for note in notes]
    text = "\n".join(lines) + "\n"
    table.to_csv(out / "fleet_table.csv", index=False)
    (out / "fleet_table.md").write_text(text)
    print(text)
    print(f"report in {out}/")


if __name__ == "__main__":
    main()
