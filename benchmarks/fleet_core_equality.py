"""The array fleet core against the per-object env on thousands of seeded episodes: every fleet task, every
output (observations, masks, ``state()``, rewards, terminations, truncations, final observations, returns,
lengths, metrics) compared at every step by ``masp.envs.fleet.compare.play_both``. Prints the episodes
compared per task (how many ended served, how many at the time limit, the requests abandoned) and stops at the
first difference. ``--max-wait`` plays every task with passenger time windows.

    python benchmarks/fleet_core_equality.py [--episodes 1000] [--tasks fleet_n2,fleet_n4,fleet_n8,fleet_n16]
        [--max-wait 8]
"""

from __future__ import annotations

import argparse
import time

from masp.envs.fleet.compare import play_both

COPIES = 8  # copies played side by side; each plays episodes // COPIES episodes in a row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000, help="episodes per task (at least 2 per copy)")
    parser.add_argument("--tasks", default="fleet_n2,fleet_n4,fleet_n8,fleet_n16")
    parser.add_argument("--seed", type=int, default=100_000, help="copy b of round r starts at seed + r * 8 + b")
    parser.add_argument("--max-wait", type=int, default=None, help="the env's max_wait (none by default)")
    args = parser.parse_args()
    rounds = -(-args.episodes // (2 * COPIES))  # each round: 8 copies, 2 episodes each (the second unseeded)
    for task in args.tasks.split(","):
        start, episodes, served, abandoned = time.perf_counter(), 0, 0, 0
        for r in range(rounds):
            # greedy stops in half the rounds, so that episodes end served as well as at the time limit
            seed, greedy = args.seed + r * COPIES, 0.9 if r % 2 else 0.3
            played = play_both(task, COPIES, seed, episodes=2, greedy=greedy, max_wait=args.max_wait)
            episodes, served = episodes + played.episodes, served + played.terminated
            abandoned += played.abandoned
        elapsed = time.perf_counter() - start
        print(
            f"{task}: {episodes} episodes identical step for step "
            f"({served} ended served, {episodes - served} at the time limit, {abandoned} requests abandoned) "
            f"in {elapsed:.0f} s"
        )


if __name__ == "__main__":
    main()
