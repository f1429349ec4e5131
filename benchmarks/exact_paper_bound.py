"""Perfect-information bound on the paper's single-shuttle demand: the optimal mean W + IV.

    python benchmarks/exact_paper_bound.py --seeds 1000 --objective service_time

Per seed, draws the paper's six requests on the 10x10 grid (made at t = 0, 0, 0, 10, 20, 30, each
boarding from the step after it is made), solves the instance exactly from the centre cell, and
measures W from the request time. Prints the mean over seeds of the optimal mean W, IV and W + IV,
and the solve time per instance. No online policy can beat this mean W + IV on the same demand.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from masp.algos.darp import GridRequest, solve_exact
from masp.algos.darp.exact import OBJECTIVES

REQUEST_TIMES = (0, 0, 0, 10, 20, 30)
GRID = 10
START = (5, 5)


def paper_requests(seed: int) -> list[GridRequest]:
    rng = np.random.default_rng(seed)
    requests = []
    for made_at in REQUEST_TIMES:
        origin = tuple(int(v) for v in rng.integers(0, GRID, size=2))
        destination = origin
        while destination == origin:
            destination = tuple(int(v) for v in rng.integers(0, GRID, size=2))
        requests.append(GridRequest(origin, destination, release_time=made_at + 1))
    return requests


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=1000)
    parser.add_argument("--objective", choices=OBJECTIVES, default="service_time")
    parser.add_argument("--capacity", type=int, default=6)
    args = parser.parse_args()

    waits, rides, elapsed = [], [], []
    for seed in range(args.seeds):
        requests = paper_requests(seed)
        began = time.perf_counter()
        solution = solve_exact(requests, START, capacity=args.capacity, objective=args.objective)
        elapsed.append(time.perf_counter() - began)
        waits.append(solution.mean_wait(REQUEST_TIMES))
        rides.append(solution.mean_in_vehicle())

    service = np.add(waits, rides)
    print(f"objective {args.objective}, capacity {args.capacity}, {args.seeds} seeds")
    print(f"mean W       {np.mean(waits):7.3f}")
    print(f"mean IV      {np.mean(rides):7.3f}")
    print(f"mean W + IV  {np.mean(service):7.3f}  (std over seeds {np.std(service):.3f})")
    print(f"solve time   {1e3 * np.mean(elapsed):7.2f} ms mean, {1e3 * np.max(elapsed):.2f} ms max per instance")


if __name__ == "__main__":
    main()
