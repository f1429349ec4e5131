"""The one evaluator: every method on the same seeded demand, metrics, tables and figures."""

from .methods import MethodSpec, available_methods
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


def __getattr__(name: str):
    if name == "write_report":  # the report needs the eval extra (pandas, scipy, matplotlib); running does not
        from .report import write_report

        return write_report
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
