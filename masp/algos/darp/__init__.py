"""Dial-a-ride (DARP): Cordeau benchmark instances, a route checker, the exact solver, the OR-Tools solver,
the grid bridge.

The modules: ``requests`` (grid requests), ``instance`` (the Cordeau reader), ``check`` (the route checker),
``exact`` (the exact solver for one shuttle), ``problem`` (what the OR-Tools solver takes and gives),
``routing`` (its OR-Tools model), ``solver`` (its search), ``grid`` (the grid's requests as a DARP).

The names below are loaded on first use, so that the pure-Python parts (requests, the exact solver,
the reader and checker) import without OR-Tools; only the problem, the solver and the grid bridge need it.
"""

from __future__ import annotations

import importlib

_HOME = {
    "check_routes": "check",
    "ExactSolution": "exact",
    "InfeasibleError": "exact",
    "solve_exact": "exact",
    "GridDarpSolution": "grid",
    "paper_darp": "grid",
    "solve_grid_darp": "grid",
    "DarpInstance": "instance",
    "read_instance": "instance",
    "Cell": "requests",
    "GridRequest": "requests",
    "manhattan": "requests",
    "DarpProblem": "problem",
    "DarpSolution": "problem",
    "DarpSolveError": "problem",
    "DarpSolverConfig": "problem",
    "problem_from_instance": "problem",
    "solve_darp": "solver",
    "solve_instance": "solver",
}
__all__ = sorted(_HOME)


def __getattr__(name: str):
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)
