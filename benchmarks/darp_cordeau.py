"""Solve the Cordeau DARP benchmark instances with the OR-Tools solver and compare to best-known costs.

    python benchmarks/darp_cordeau.py --set a --iterations 100 --workers 2
    python benchmarks/darp_cordeau.py --instances a2-16 a8-96 --iterations 20

Prints one row per instance (cost, best-known cost, gap, requests served, time) and a summary, and
writes the rows to a CSV file. The search budget is a number of ruin-and-recreate steps, so costs are the
same on every machine and run; only the times vary. ``--time-limit`` adds a wall-clock cap, which makes
the costs depend on machine speed and load wherever it binds. Instances (shipped in masp/data/darp):
Cordeau (2006) and Ropke, Cordeau & Laporte (2007) 'a'/'b' sets, Cordeau & Laporte (2003) 'pr' set.
"""

from __future__ import annotations

import argparse
import csv
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

from rich.console import Console
from rich.table import Table

from masp.algos.darp import DarpSolveError, DarpSolverConfig, read_instance, solve_instance
from masp.data import data_path

SETS = {"a": "a*.txt", "b": "b*.txt", "pr": "pr[0-9][0-9]"}


@dataclass
class Row:
    instance: str
    vehicles: int
    requests: int
    cost: float
    bks: float
    gap_pct: float
    served: int
    time_s: float
    status: str


def best_known(path: Path) -> dict[str, float]:
    with path.open() as handle:
        return {row["instance"]: float(row["bks_cost"]) for row in csv.DictReader(handle) if row["bks_cost"]}


def instance_files(data: Path, name_set: str, names: list[str] | None) -> list[Path]:
    folder = data / "instances"
    if names:
        files = [folder / name if (folder / name).exists() else folder / f"{name}.txt" for name in names]
        missing = [str(f) for f in files if not f.exists()]
        if missing:
            raise SystemExit(f"unknown instance(s): {', '.join(missing)}")
        return files
    patterns = SETS.values() if name_set == "all" else [SETS[name_set]]
    return sorted({f for pattern in patterns for f in folder.glob(pattern)}, key=_natural_key)


def _natural_key(path: Path) -> tuple:
    """a2-16 < a2-20 < a3-18 < ... < a8-96 < b2-16 < ... < pr01."""
    stem = path.name.removesuffix(".txt")
    prefix = stem.rstrip("0123456789-")
    numbers = tuple(int(part) for part in stem[len(prefix) :].split("-") if part)
    return prefix, numbers


def solve_one(job: tuple[Path, DarpSolverConfig, float]) -> Row:
    path, config, bks = job
    instance = read_instance(path)
    try:
        solution = solve_instance(instance, config)
    except (DarpSolveError, ValueError, AssertionError) as error:
        return Row(
            instance.name,
            instance.n_vehicles,
            instance.n_requests,
            math.nan,
            bks,
            math.nan,
            0,
            math.nan,
            f"error: {error}",
        )
    gap = 100 * (solution.cost / bks - 1) if math.isfinite(bks) and solution.feasible else math.nan
    return Row(
        instance.name,
        instance.n_vehicles,
        instance.n_requests,
        solution.cost,
        bks,
        gap,
        solution.served,
        solution.wall_time_s,
        "ok" if solution.feasible else solution.status,
    )


def report(rows: list[Row], console: Console) -> None:
    table = Table(title="OR-Tools DARP on Cordeau instances")
    for column in ("instance", "K", "n", "cost", "bks", "gap %", "served", "time s", "status"):
        table.add_column(column, justify="left" if column in ("instance", "status") else "right")
    for r in rows:
        table.add_row(
            r.instance,
            str(r.vehicles),
            str(r.requests),
            f"{r.cost:.2f}",
            f"{r.bks:.2f}",
            f"{r.gap_pct:.2f}",
            f"{r.served}/{r.requests}",
            f"{r.time_s:.1f}",
            r.status,
        )
    console.print(table)
    gaps = [r.gap_pct for r in rows if math.isfinite(r.gap_pct)]
    all_served = sum(r.served == r.requests for r in rows)
    console.print(
        f"instances {len(rows)}, all requests served in {all_served}, total time {sum(r.time_s for r in rows):.0f} s"
    )
    if gaps:
        console.print(
            f"gap to best known over {len(gaps)} instances: mean {sum(gaps) / len(gaps):.2f} %, worst {max(gaps):.2f} %"
        )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", choices=[*SETS, "all"], default="a", help="instance set (default a)")
    parser.add_argument("--instances", nargs="+", help="instance names, overriding --set")
    parser.add_argument(
        "--iterations",
        type=int,
        default=100,
        help="ruin-and-recreate steps per instance, the deterministic search budget (default 100)",
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        help="optional wall-clock cap in seconds per instance; costs vary between runs where it binds",
    )
    parser.add_argument("--workers", type=int, default=1, help="instances solved in parallel, one core each")
    parser.add_argument("--first-solution", default=DarpSolverConfig.first_solution_strategy)
    parser.add_argument("--metaheuristic", default=DarpSolverConfig.local_search_metaheuristic)
    parser.add_argument(
        "--restarts",
        type=int,
        default=1,
        help="searches from different first solutions (default 1: with LNS, the effort is better spent improving one)",
    )
    parser.add_argument(
        "--no-lns",
        dest="lns",
        action="store_false",
        help="run --metaheuristic for --solution-limit solutions instead of ruin-and-recreate LNS",
    )
    parser.add_argument(
        "--solution-limit",
        type=int,
        help="solutions per OR-Tools search (needed with --no-lns unless --time-limit is given)",
    )
    parser.add_argument("--data", type=Path, help="folder with instances/ and bks.csv (default: masp/data/darp)")
    parser.add_argument("--results", type=Path, help="CSV output (default benchmarks/results/darp_<set>.csv)")
    args = parser.parse_args(argv)

    try:
        config = DarpSolverConfig(
            first_solution_strategy=args.first_solution,
            local_search_metaheuristic=args.metaheuristic,
            lns_iterations=args.iterations,
            solution_limit=args.solution_limit,
            time_limit_s=args.time_limit,
            restarts=args.restarts,
            lns=args.lns,
        )
    except ValueError as error:
        parser.error(str(error))
    data = args.data or data_path("darp")
    bks = best_known(data / "bks.csv")
    files = instance_files(data, args.set, args.instances)
    jobs = [(f, config, bks.get(f.name.removesuffix(".txt"), math.nan)) for f in files]
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(solve_one, jobs))
    else:
        rows = [solve_one(job) for job in jobs]

    report(rows, Console())
    results = args.results or Path(__file__).parent / "results" / f"darp_{'custom' if args.instances else args.set}.csv"
    results.parent.mkdir(parents=True, exist_ok=True)
    with results.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(asdict(rows[0])))
        writer.writeheader()
        writer.writerows(asdict(r) for r in rows)
    Console().print(f"results written to {results}")


if __name__ == "__main__":
    main()
