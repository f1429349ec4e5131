"""Which configs the array core covers: the stop-action fleets of the fleet tasks and their variations.

The core plays ``action_mode="stop"`` fleets with the full observation in the heading frame, the guidance off,
the service reward and drawn demand (Poisson or the paper's schedule), with any fleet, grid, capacity,
listing sizes, horizon, loads, start places, reward sharing, ``state_future_requests``, ``max_ride`` and
``max_wait`` (config-wide, as the drawn demand gives every request the config's). What it does not cover (the
paper's observation and guidance, turn actions, scenarios, the published env's quirks, the other-shuttle
extras, rendering) is refused in one line naming each option.
"""

from __future__ import annotations

import functools
from typing import Any

from masp.demand import NodeDemand
from masp.networks import RoadNetwork

from ..shuttle.config import Quirks, ShuttleConfig, build_config
from ..shuttle.tasks import TASKS, on_network, task_options

# Each option the core fixes, and the value it needs.
REQUIRED: dict[str, Any] = {
    "observation": "full",
    "observation_frame": "heading",
    "action_mode": "stop",
    "stay_action": True,
    "guidance": "off",
    "reward": "service",
    "other_onboard_observed": 0,
    "other_targets_observed": False,
    "render_mode": None,
}
DEMANDS = ("poisson", "paper")
# The options of the grid alone: on a road network the network holds the places, ``start_nodes`` the starts,
# and offsets are in the network's own axes.
GRID_ONLY = ("grid_size", "start_cells", "start_headings", "observation_frame")
# The options of the network core's observation, not of the config: vector_env takes them as keywords, and a
# network task's options may carry them as its defaults.
NETWORK_ONLY = ("others_observed",)


def core_config(task: str | None = None, *, on_network: bool = False, **options: Any) -> ShuttleConfig:
    """The validated config of ``task`` and ``options`` (as ``shuttle_v0.parallel_env`` builds it), if the
    array core covers it; a one-line ValueError naming every option it does not cover otherwise.

    ``on_network``: the fleet drives on a road network, where the grid's own options (``GRID_ONLY``) mean
    nothing: given as options they are refused in one line; a task's are dropped (its fleet, demand and
    listings kept)."""
    if on_network:
        options = _network_options(task, options)
        task = None
    config = build_config(task=task, **options)
    required = {k: v for k, v in REQUIRED.items() if not (on_network and k in GRID_ONLY)}
    refused = [
        f"{name}={getattr(config, name)!r} (it needs {value!r})"
        for name, value in required.items()
        if getattr(config, name) != value
    ]
    if config.demand not in DEMANDS:
        refused.append(f"demand={config.demand!r} (it needs one of {', '.join(map(repr, DEMANDS))})")
    quirks = [name for name, on in vars(config.quirks).items() if on] if config.quirks != Quirks() else []
    refused += [f"{name}=True (the published env's quirk)" for name in quirks]
    if refused:
        raise ValueError(f"the array fleet core does not cover {'; '.join(refused)}")
    return config


@functools.cache
def task_network(task: str) -> RoadNetwork:
    """The road network of the network task ``task`` (built once: every env of the task shares its tables)."""
    return TASKS[task].network()


@functools.cache
def task_demand(task: str | None) -> NodeDemand | None:
    """The requests of the network task ``task`` over its network (built once), None where the task has none."""
    return TASKS[task].demand() if on_network(task) and TASKS[task].demand is not None else None


def task_others_observed(task: str | None) -> int | None:
    """The network task ``task``'s ``others_observed`` (None, all others, for any other task)."""
    return TASKS[task].options.get("others_observed") if on_network(task) else None


def _network_options(task: str | None, options: dict[str, Any]) -> dict[str, Any]:
    given = [name for name in GRID_ONLY if name in options]
    if given:
        raise ValueError(
            f"on a road network {', '.join(given)} do not apply (the network holds the places, start_nodes "
            "places the vehicles): leave them out"
        )
    base = task_options(task) if task is not None else {}
    return {**{k: v for k, v in base.items() if k not in GRID_ONLY + NETWORK_ONLY}, **options}
