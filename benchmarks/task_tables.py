"""The results table of each named benchmark task (docs/tasks.md): every baseline on the task's fixed seeds.

For each task it runs ``masp.eval.tasks.table_methods`` (its shipped models first, plus any ``--also`` method)
on the task's seeds through the one evaluator, writes the full report to ``RESULTS/<task>/`` and prints a
Markdown table: mean W, IV and W+IV over served passengers, the share served, the paired W+IV difference to
the task's baseline (the last method: the exact bound on one shuttle, rolling-horizon OR-Tools on fleets)
with its 95% CI, and the wall milliseconds per decision on this machine (mean, and 99th percentile: the
mean over episodes of each one's; an offline method makes one decision, its whole schedule).

    python benchmarks/task_tables.py [--tasks paper corrected fleet_n2 fleet_n4 fleet_n8 fleet_n16]
        [--also fleet_n4:mine=mappo:runs/mappo_n4/mappo_final.pt] [--episodes N] [--workers 2] [--results results/tasks]

Every column but the milliseconds is the same on a rerun (the OR-Tools rows run on step budgets, not time).
"""

from __future__ import annotations

import argparse

from masp.core.outputs import check_replaceable, replacing_folder
from masp.envs.shuttle.tasks import TASKS
from masp.eval import episodes_from_seeds, evaluate, write_report
from masp.eval.maps import episode_clock
from masp.eval.methods import MethodSpec
from masp.eval.tasks import table_methods


def compact_table(summary: dict) -> str:
    """One line per method: W, IV, W+IV (± 95% CI), served %, episodes ended early (left out of the means),
    paired W+IV - baseline, ms per decision (mean, p99)."""
    baseline = summary["baseline"]
    lines = [
        f"| method | W | IV | W+IV | served % | ended early | W+IV - {baseline}, paired (95% CI) | ms / decision "
        "| p99 ms |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for method, stats in summary["methods"].items():
        service = stats["mean_service"]
        half = (service["ci95"][1] - service["ci95"][0]) / 2
        paired = summary["paired"].get(method, {}).get("mean_service")
        vs = (
            f"{paired['mean_diff']:+.2f} ({paired['diff_ci95'][0]:+.2f} .. {paired['diff_ci95'][1]:+.2f})"
            if paired
            else ""
        )
        lines.append(
            f"| {method} | {stats['mean_wait']['mean']:.2f} | {stats['mean_in_vehicle']['mean']:.2f} "
            f"| {service['mean']:.2f} ± {half:.2f} | {100 * stats['served_rate']:.2f} "
            f"| {stats['episodes_ended_early']} | {vs} | {_ms(stats['decision_ms']['mean'])} "
            f"| {_ms(stats['decision_ms_p99']['mean'])} |"
        )
    return "\n".join(lines)


def city_table(summary: dict) -> str:
    """A city task's line per method: served %, rejected per episode, the paired unserved share - baseline, W, IV,
    W+IV (± 95% CI), the paired W+IV - baseline, detour, occupancy, empty driving %, ms per decision (mean, p99)."""
    baseline = summary["baseline"]
    lines = [
        f"| method | served % | rejected / episode | unserved % - {baseline}, paired (95% CI) | W | IV | W+IV "
        f"| W+IV - {baseline}, paired (95% CI) | detour | occupancy | empty driving % | ms / decision | p99 ms |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for method, stats in summary["methods"].items():
        service = stats["mean_service"]
        half = (service["ci95"][1] - service["ci95"][0]) / 2
        paired = summary["paired"].get(method, {})
        lines.append(
            f"| {method} | {100 * stats['served_rate']:.2f} | {stats['abandoned']['mean']:.1f} "
            f"| {_paired(paired.get('unserved_rate'), 100)} | {stats['mean_wait']['mean']:.2f} "
            f"| {stats['mean_in_vehicle']['mean']:.2f} | {service['mean']:.2f} ± {half:.2f} "
            f"| {_paired(paired.get('mean_service'))} | {stats['mean_detour']['mean']:.3f} "
            f"| {stats['mean_occupancy']['mean']:.2f} | {100 * stats['empty_share']['mean']:.1f} "
            f"| {_ms(stats['decision_ms']['mean'])} | {_ms(stats['decision_ms_p99']['mean'])} |"
        )
    return "\n".join(lines)


def _paired(paired: dict | None, scale: float = 1) -> str:
    if not paired:
        return ""
    low, high = (scale * bound for bound in paired["diff_ci95"])
    return f"{scale * paired['mean_diff']:+.2f} ({low:+.2f} .. {high:+.2f})"


def _ms(value: float) -> str:
    return f"{value:.3g}" if value < 100 else f"{value:,.0f}"


def run_task(name: str, also: list[str], episodes: int | None, workers: int, results: str, force: bool) -> str:
    task = TASKS[name]
    episodes = episodes or task.episodes
    *baselines, reference = table_methods(name)
    methods = [*baselines, *also, reference]  # the reference stays last: the paired baseline
    clock = episode_clock({"task": name})  # a city task's steps have a length: its numbers per quarter hour
    seeds = episodes_from_seeds(episodes, task.seed)
    rows = evaluate(methods, {"task": name}, seeds, workers=workers, keep_passengers=clock is not None)
    meta = {"task": name, "methods": methods, "episodes": episodes, "base_seed": task.seed}
    with replacing_folder(f"{results}/{name}", force) as staging:
        summary = write_report(rows, staging, meta=meta, clock=clock)
    header = f"### `{name}`: {task.summary}\n\n{episodes} episodes, seeds {task.seed:,} + i\n\n"
    return header + (city_table(summary) if clock else compact_table(summary))


def add_task_run_options(parser: argparse.ArgumentParser, task: str, results: str) -> None:
    """The options of a benchmark that scores methods on one task's seeds: ``--task``, ``--episodes``,
    ``--seed`` (default: the task table's), ``--workers``, ``--force`` and ``--results`` (its folder)."""
    parser.add_argument("--task", choices=sorted(TASKS), default=task)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, help="first episode's seed (default: the task table's)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--force", action="store_true", help="replace a results folder masp did not write")
    parser.add_argument("--results", default=results)


def run_on_task(args: argparse.Namespace, methods: list, **meta) -> tuple[list[dict], dict, int]:
    """``methods`` on ``args.task``'s episodes, the report written to ``args.results/<task>`` (checked before the
    episodes, not after): the rows, the summary and the first episode's seed."""
    folder = f"{args.results}/{args.task}"
    try:
        check_replaceable(folder, args.force)
    except ValueError as exc:
        raise SystemExit(str(exc)) from None
    seed = TASKS[args.task].seed if args.seed is None else args.seed
    rows = evaluate(methods, {"task": args.task}, episodes_from_seeds(args.episodes, seed), workers=args.workers)
    meta = {"task": args.task, "episodes": args.episodes, "base_seed": seed, **meta}
    with replacing_folder(folder, args.force) as out:
        summary = write_report(rows, out, meta=meta)
    return rows, summary, seed


def parse_also(items: list[str]) -> dict[str, list[str]]:
    """``TASK:METHOD`` items, checked before any episode runs."""
    also: dict[str, list[str]] = {}
    for item in items:
        task, sep, method = item.partition(":")
        if not sep or task not in TASKS:
            raise SystemExit(f"--also takes TASK:METHOD with TASK one of {', '.join(TASKS)}, got {item!r}")
        MethodSpec.parse(method)
        also.setdefault(task, []).append(method)
    return also


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", choices=list(TASKS), default=list(TASKS))
    parser.add_argument("--also", nargs="*", default=[], metavar="TASK:METHOD", help="e.g. a model of your own")
    parser.add_argument("--episodes", type=int, default=None, help="default: each task's own count")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--force", action="store_true", help="replace a results folder masp did not write")
    parser.add_argument("--results", default="results/tasks")
    args = parser.parse_args()
    also = parse_also(args.also)
    for name in args.tasks:  # every task's results folder checked before the first task runs
        try:
            check_replaceable(f"{args.results}/{name}", args.force)
        except ValueError as exc:
            raise SystemExit(str(exc)) from None
    for name in args.tasks:
        print(
            run_task(name, also.get(name, []), args.episodes, args.workers, args.results, args.force),
            end="\n\n",
            flush=True,
        )


if __name__ == "__main__":
    main()
