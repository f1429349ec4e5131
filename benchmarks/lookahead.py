"""Look-ahead planners against the myopic ones, on a task's fixed seeds: W+IV and milliseconds per decision.

Runs the task's strongest myopic planners and the look-ahead planner (``masp.algos.planners.lookahead``) for
every number of sampled scenarios in ``--scenarios`` and every decision ``--rules``, on the same seeded
episodes through the one evaluator, writes the full report to ``RESULTS/<task>/`` and prints the
compact table of ``task_tables.py``: paired W+IV differences to the task's rolling-horizon planner (the
last method), and ms per decision on this machine.

    python benchmarks/lookahead.py --task corrected [--episodes 200] [--scenarios 4 8 16 32]
        [--rules consensus expectation] [--horizon 10] [--orders 1] [--seed S] [--workers 2]
        [--results results/lookahead]

``expectation`` re-plans every scenario for every move (one shuttle: exact solver); ``consensus`` plans
each scenario once. On fleets only ``consensus`` is practical: cheapest insertion per scenario, the best of
``--orders`` insertion orders (``reinsert_6`` uses 6 for the present alone). Every column but
the milliseconds is the same on a rerun.
"""

from __future__ import annotations

import argparse

from task_tables import add_task_run_options, compact_table, run_on_task

from masp.envs.shuttle.config import build_config
from masp.eval.methods import MethodSpec

MYOPIC_SINGLE = ("nearest", "reinsert", "reinsert_6")
MYOPIC_FLEET = ("dispatch", "reinsert", "reinsert_6")
ROLLING_SINGLE = MethodSpec("rolling_exact")
ROLLING_FLEET = MethodSpec("rolling_ortools", {"lns_iterations": 0}, "rolling_ortools")  # as in the task tables


def methods(task: str, scenarios: list[int], rules: list[str], horizon: int, orders: int) -> list[str | MethodSpec]:
    single = build_config(task=task).n_shuttles == 1
    planner, solver = ("lookahead_exact", {}) if single else ("lookahead_insert", {"orders": orders})
    suffix = "" if single else f" orders={orders}"
    lookahead = [
        MethodSpec(
            planner, {"scenarios": k, "horizon": horizon, "rule": rule, **solver}, f"{planner} {rule} K={k}{suffix}"
        )
        for rule in rules
        for k in scenarios
    ]
    if single:
        return [*MYOPIC_SINGLE, *lookahead, ROLLING_SINGLE]
    return [*MYOPIC_FLEET, *lookahead, ROLLING_FLEET]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_task_run_options(parser, "corrected", "results/lookahead")
    parser.add_argument("--scenarios", type=int, nargs="+", default=[4, 8, 16, 32])
    parser.add_argument("--rules", nargs="+", choices=("consensus", "expectation"), default=["consensus"])
    parser.add_argument("--horizon", type=int, default=10)
    parser.add_argument("--orders", type=int, default=1, help="fleets: insertion orders per scenario plan")
    args = parser.parse_args()
    specs = methods(args.task, args.scenarios, args.rules, args.horizon, args.orders)
    _, summary, seed = run_on_task(args, specs, horizon=args.horizon, orders=args.orders)
    print(f"\n{args.task}: {args.episodes} episodes from seed {seed}, horizon {args.horizon}\n")
    print(compact_table(summary))


if __name__ == "__main__":
    main()
