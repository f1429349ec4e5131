"""What each named benchmark task's results table runs: the learned models shipped for it, then every
baseline that applies, with its search budget.

``masp evaluate --task NAME`` runs these methods on the task's seeds unless told otherwise, and
``benchmarks/task_tables.py`` writes the tables of ``docs/tasks.md`` from them. The tasks themselves (env
settings, seeds, episode counts) are ``masp.envs.shuttle.tasks.TASKS``; the shipped models are the entries
of ``masp/data/pretrained/models.json``, named as the README's rows name them (``mappo:pretrained:fleet_n4``).
"""

from __future__ import annotations

import json

from masp.data import PRETRAINED_MODELS
from masp.envs.shuttle_v0 import TASKS, task_config

from .methods import PRETRAINED, MethodSpec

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


# Fleets of hundreds: the planners that keep up there (the insertion planners try every vehicle's route for
# every request, and OR-Tools every pair: minutes a step at 1,000 vehicles).
LARGE_FLEET = 100
_LARGE = ("nearest", "random")
# The city tasks (a demand over a street network): batch assignment against k-nearest insertion, the paired
# comparison issue #27 asks for; the full insertion dispatcher only below LARGE_FLEET (it tries every vehicle for
# every request: ~20 s an episode at 50 vehicles, growing with the fleet and the requests). Rolling OR-Tools is
# left out: it re-plans the whole fleet whenever a request appears, nearly every 10 s step here, at 7.7 s of CPU a
# decision over helsinki_50's first 20 steps.
# batch_assign re-assigns every step with trips of up to 3 requests: on 4 validation episodes of helsinki_200 (seeds
# 7,000,000 + i, never the table's) its defaults (every 3 steps, trips of 2) served fewer than insertion_knn, these
# more (docs/city.md).
_CITY = (MethodSpec("batch_assign", {"every": 1, "max_trip": 3}), "nearest", "insertion_knn")
# Without a shipped model, the report's subject is the strongest online planner (docs/tasks.md).
_SINGLE_SUBJECT, _FLEET_SUBJECT = "rolling_exact", "reinsert_6"


def shipped_models(task: str) -> list[str]:
    """The learned models that ship for ``task``, as methods (``policy:pretrained:paper_full``), in the
    order ``models.json`` lists them."""
    models = json.loads(PRETRAINED_MODELS.read_text())
    return [f"{model['method']}:{PRETRAINED}{name}" for name, model in models.items() if model["task"] == task]


def table_methods(task: str) -> list[str | MethodSpec]:
    """The methods of ``task``'s results table: the report's subject first (its shipped learned model, else
    its strongest online planner), then the other shipped models and baselines, the paired comparisons'
    baseline (the task's reference method) last; the paper-style tables and figures compare the first with
    the last."""
    config = task_config(task)  # the task's settings over the env's defaults
    if TASKS[task].demand is not None:
        return [_CITY[0], *(["dispatch"] if config.n_shuttles < LARGE_FLEET else []), *_CITY[1:]]
    if config.n_shuttles >= LARGE_FLEET:
        return list(_LARGE)
    if config.n_shuttles > 1:
        baselines, subject = [*_FLEET, *_FLEET_SOLVERS], _FLEET_SUBJECT
    else:
        guided = ["guided"] if config.guidance == "paper" else []
        baselines, subject = [*_SINGLE[:1], *guided, *_SINGLE[1:], *_SINGLE_SOLVERS], _SINGLE_SUBJECT
    learned = shipped_models(task)
    if not learned:  # the planner moves to the front, the order of the rest is kept
        return [subject, *(m for m in baselines if m != subject)]
    return [*learned, *baselines]
