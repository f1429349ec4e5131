"""The one evaluator: every method on the same seeded demand, metrics, tables and figures."""

from .methods import MethodSpec, available_methods
from .report import write_report
from .runner import Episode, episodes_from_scenarios, episodes_from_seeds, evaluate

__all__ = [
    "Episode",
    "MethodSpec",
    "available_methods",
    "episodes_from_scenarios",
    "episodes_from_seeds",
    "evaluate",
    "write_report",
]
