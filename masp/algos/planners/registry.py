"""Every planner by name: the one registry the evaluator, the demonstration recorder and the trainers
read. A planner is a policy that routes itself from the env's world (see ``masp.algos.planners``).

``make_planner(name)`` builds one. ``markov=True`` asks for the variant that acts on the present state
only, as an expert that labels states a learner visited must (DAgger): the rolling-horizon planners then
re-plan at every step instead of only when a request appears. OR-Tools is imported only by the
``rolling_ortools`` planner, when it is built.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from masp.algos.planners.guided import GuidedPolicy
from masp.algos.planners.heuristics import NearestPolicy, WaitAwarePolicy
from masp.algos.planners.insertion import (
    InsertionDispatcher,
    KnnInsertionDispatcher,
    ReinsertionDispatcher,
    RollingHorizonPolicy,
)
from masp.core.episode import Policy, RandomPolicy
from masp.core.extras import require

# Planners route themselves; the paper's guidance is a learning aid that would overrule them, so by
# default they drive with it switched off (the demand does not depend on it), and steer by headings.
PLANNER_ENV = {"guidance": "off", "action_mode": "turn"}


@dataclass(frozen=True)
class Planner:
    make: Callable[..., Policy]  # (markov: bool, **options) -> a fresh policy
    env: dict = field(default_factory=dict)  # env options it drives in by default


def _fixed(make: Callable[[], Policy]) -> Callable[..., Policy]:
    """A planner without options whose actions depend on the present state either way."""
    return lambda markov=False: make()


def _rolling(solver: str) -> Callable[..., Policy]:
    def make(markov: bool = False, **budget) -> Policy:
        """``budget`` (OR-Tools only): ``lns_iterations`` (default ``replan.REPLAN_LNS_ITERATIONS``),
        ``solution_limit`` (a deterministic cap on each search) and ``time_limit_s`` (a wall-time cap,
        which makes re-plans depend on machine speed where it binds)."""
        from masp.algos.planners import replan

        if solver == "exact":
            if budget:
                raise TypeError(f"rolling_exact takes no budget, got {sorted(budget)}")
            solve = replan.exact_replanner()
        else:
            require("darp", "rolling_ortools")
            solve = replan.ortools_replanner(**budget)
        return RollingHorizonPolicy(solve, f"rolling_{solver}", every_step=markov)

    return make


def _lookahead(solver: str) -> Callable[..., Policy]:
    def make(
        markov: bool = False, scenarios: int = 8, horizon: int = 10, rule: str = "consensus", **solver_options
    ) -> Policy:
        """Plans on ``scenarios`` sampled futures of ``horizon`` steps at every step, so it is Markov
        either way (``masp.algos.planners.lookahead``); ``solver_options``: ``orders`` for the insertion one."""
        from masp.algos.planners import replan
        from masp.algos.planners.lookahead import LookaheadPolicy

        make_solver = replan.exact_replanner if solver == "exact" else replan.insertion_replanner
        return LookaheadPolicy(make_solver(**solver_options), f"lookahead_{solver}", scenarios, horizon, rule)

    return make


def _knn_insertion(markov: bool = False, **options) -> Policy:
    """``k`` (default 8), ``max_wait`` and ``max_delay`` (``KnnInsertionDispatcher``); keeps routes: not markov."""
    return KnnInsertionDispatcher(**options)


def _batch_assign(markov: bool = False, **options) -> Policy:
    """``every``, ``k``, ``max_trip``, ``max_wait``, ``max_delay``, ``penalty``, ``max_deterministic_time`` and
    ``seed`` (``masp.algos.planners.batch``); CP-SAT is OR-Tools' (the darp extra)."""
    require("darp", "batch_assign")
    from masp.algos.planners.batch import BatchAssignDispatcher

    return BatchAssignDispatcher(**options)


PLANNERS: dict[str, Planner] = {
    "random": Planner(_fixed(RandomPolicy)),
    "guided": Planner(_fixed(GuidedPolicy)),  # follows the paper's guidance, so it drives with it on
    "nearest": Planner(_fixed(NearestPolicy), PLANNER_ENV),
    "wait_aware": Planner(_fixed(WaitAwarePolicy), PLANNER_ENV),
    "dispatch": Planner(_fixed(InsertionDispatcher), PLANNER_ENV),  # keeps routes: not markov
    "insertion_knn": Planner(_knn_insertion, PLANNER_ENV),  # the k nearest vehicles, time windows
    "batch_assign": Planner(_batch_assign, PLANNER_ENV),  # trips re-assigned by CP-SAT every few steps
    "reinsert": Planner(_fixed(ReinsertionDispatcher), PLANNER_ENV),
    "reinsert_6": Planner(_fixed(lambda: ReinsertionDispatcher(orders=6)), PLANNER_ENV),  # best of 6 orders
    "rolling_exact": Planner(_rolling("exact"), PLANNER_ENV),  # one shuttle only
    "rolling_ortools": Planner(_rolling("ortools"), PLANNER_ENV),
    "lookahead_exact": Planner(_lookahead("exact"), PLANNER_ENV),  # one shuttle only
    "lookahead_insert": Planner(_lookahead("insert"), PLANNER_ENV),
}


def make_planner(name: str, markov: bool = False, **options) -> Policy:
    if name not in PLANNERS:
        raise ValueError(f"unknown planner {name!r}; choose one of {', '.join(PLANNERS)}")
    return PLANNERS[name].make(markov=markov, **options)
