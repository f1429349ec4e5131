"""Dial-a-ride (DARP): Cordeau benchmark instances, a route checker, the exact solver, the OR-Tools solver,
the grid bridge.

The names below are loaded on first use, so that the pure-Python parts (requests, the exact solver,
the reader and checker) import without OR-Tools; only the solver and the grid bridge need it.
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
    "DarpProblem": "solver",
    "DarpSolution": "solver",
    "DarpSolveError": "solver",
    "DarpSolverConfig": "solver",
    "problem_from_instance": "solver",
    "solve_darp": "solver",
    "solve_instance": "solver",
}
__all__ = sorted(_HOME)


def __getattr__(name: str):
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)
