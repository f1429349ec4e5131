"""The value-guided dispatcher (ADP, ``masp.algos.value``) against the planners it must beat, on one seed block.

Runs each trained value (``--model LABEL=PATH``, or ``adp:pretrained:NAME``'s ``pretrained:NAME``), the same
dispatcher with the value switched off (the first model's file with weight 0: by construction ``reinsert_6``'s
actions, run here so the paired figure is measured, not assumed) and the planners it must beat, on the same
seeded episodes through the one evaluator: on a fleet ``reinsert_6`` and rolling-horizon OR-Tools with one
search per re-plan (``lns_iterations`` 0, as the fleet tables run it); on one shuttle ``rolling_exact`` and
``reinsert_6``. Writes the report to ``RESULTS/<task>/`` and prints W, IV, W+IV, served counts,
ms per decision (mean, p99) and the paired W+IV differences (95% CI) of every model against the value off
and each reference, with whether it served at least as many passengers as each.

    python benchmarks/adp.py --task fleet_n4 --model adp=runs/adp_fleet_n4/adp_value.pt --episodes 200
        [--seed 100000] [--workers 2] [--results results/adp]

Tune on a validation block (``--seed 7000000``); the task's table seeds (``fleet_n4``: 200 from 100,000)
are for the final figures only.
"""

from __future__ import annotations

import argparse

from masp.eval.methods import MethodSpec
from masp.eval.stats import compare, frame

OFF = "value off"
FLEET = (MethodSpec("reinsert_6"), MethodSpec("rolling_ortools", {"lns_iterations": 0}, "rolling_ortools"))
ONE_SHUTTLE = (MethodSpec("rolling_exact"), MethodSpec("reinsert_6"))


def specs(models: list[str], references: tuple[MethodSpec, ...]) -> tuple[list[MethodSpec], list[str]]:
    """The methods, and the labels of the trained values among them."""
    labelled = []
    for text in models:
        label, sep, path = text.partition("=")
        label, path = (label, path) if sep else (f"adp{len(labelled) or ''}", text)
        labelled.append(MethodSpec("adp", {"path": path}, label))
    off = MethodSpec("adp", {"path": labelled[0].options["path"], "weight": 0.0}, OFF)
    return [*labelled, off, *references], [spec.title for spec in labelled]


def paired_lines(rows: list[dict], labels: list[str], references: tuple[MethodSpec, ...]) -> list[str]:
    df = frame(rows)
    lines = ["| method | vs | W+IV difference, paired (95% CI) | served | reference served | serves at least as many |"]
    lines.append("|---|---|---|---|---|---|")
    for reference in (OFF, *(spec.title for spec in references)):
        paired = compare(df, reference)
        for label in labels:
            entry = paired[label]["mean_service"]
            low, high = entry["diff_ci95"]
            lines.append(
                f"| {label} | {reference} | {entry['mean_diff']:+.3f} ({low:+.3f} .. {high:+.3f}) | {entry['served']} "
                f"| {entry['baseline_served']} | {'yes' if not entry['serves_fewer'] else 'NO'} |"
            )
    return lines


def main() -> None:
    from task_tables import add_task_run_options, compact_table, run_on_task

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_task_run_options(parser, "fleet_n4", "results/adp")
    parser.add_argument("--model", action="append", required=True, help="LABEL=PATH of a trained value (repeatable)")
    args = parser.parse_args()
    from masp.envs.shuttle.config import build_config

    references = ONE_SHUTTLE if build_config(task=args.task).n_shuttles == 1 else FLEET
    methods, labels = specs(args.model, references)
    rows, summary, seed = run_on_task(args, methods, models=args.model)
    print(f"\n{args.task}: {args.episodes} episodes from seed {seed}\n")
    print(compact_table(summary))
    print()
    print("\n".join(paired_lines(rows, labels, references)))


if __name__ == "__main__":
    main()
