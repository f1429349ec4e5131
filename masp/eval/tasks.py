"""What each named benchmark task's results table runs: every baseline that applies, with its search budget.

``masp evaluate --task NAME`` runs these methods on the task's seeds unless told otherwise, and
``benchmarks/task_tables.py`` writes the tables of ``docs/tasks.md`` from them. The tasks themselves (env
settings, seeds, episode counts) are ``masp.envs.shuttle.tasks.TASKS``.
"""

from __future__ import annotations

from masp.envs.shuttle.config import build_config

from .methods import MethodSpec

# Every single-shuttle method; `guided` only where the env guides (it follows the guidance).
_SINGLE = ("random", "nearest", "wait_aware", "dispatch", "reinsert", "reinsert_6", "rolling_exact")
_SINGLE_SOLVERS = ("rolling_ortools", "offline_darp", "offline_service", "exact_bound")
# On fleets the OR-Tools rows run one deterministic search each (lns_iterations 0: the first solution and
# OR-Tools' descent, no ruin-and-recreate steps): the default step budgets take minutes per episode there.
# offline_service is left out: its descent alone takes ~30 s per N = 4 episode (docs/tasks.md).
_FLEET = ("random", "nearest", "wait_aware", "dispatch", "reinsert", "reinsert_6")
_FLEET_SOLVERS = (
    MethodSpec("offline_darp", {"lns_iterations": 0}),
    MethodSpec("rolling_ortools", {"lns_iterations": 0}),  # the strongest online baseline: compared against
)


def table_methods(task: str) -> list[str | MethodSpec]:
    """The methods of ``task``'s results table, the paired comparisons' baseline last."""
    config = build_config(task=task)  # the task's settings over the env's defaults
    if config.n_shuttles > 1:
        return [*_FLEET, *_FLEET_SOLVERS]
    guided = ["guided"] if config.guidance == "paper" else []
    return [*_SINGLE[:1], *guided, *_SINGLE[1:], *_SINGLE_SOLVERS]
