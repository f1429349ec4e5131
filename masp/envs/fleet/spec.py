"""Which configs the array core covers: the stop-action fleets of the fleet tasks and their variations.

The core plays ``action_mode="stop"`` fleets with the full observation in the heading frame, the guidance off,
the service reward and drawn demand (Poisson or the paper's schedule), with any fleet, grid, capacity,
listing sizes, horizon, loads, start places, reward sharing and ``state_future_requests``. What it does not
cover (the paper's observation and guidance, turn actions, ``max_wait``'s abandonment, scenarios, the
published env's quirks, the other-shuttle extras, rendering) is refused in one line naming each option.
"""

from __future__ import annotations

from typing import Any

from ..shuttle.config import Quirks, ShuttleConfig, build_config

# Each option the core fixes, and the value it needs.
REQUIRED: dict[str, Any] = {
    "observation": "full",
    "observation_frame": "heading",
    "action_mode": "stop",
    "stay_action": True,
    "guidance": "off",
    "reward": "service",
    "max_wait": None,
    "other_onboard_observed": 0,
    "other_targets_observed": False,
    "render_mode": None,
}
DEMANDS = ("poisson", "paper")


def core_config(task: str | None = None, **options: Any) -> ShuttleConfig:
    """The validated config of ``task`` and ``options`` (as ``shuttle_v0.parallel_env`` builds it), if the
    array core covers it; a one-line ValueError naming every option it does not cover otherwise."""
    config = build_config(task=task, **options)
    refused = [
        f"{name}={getattr(config, name)!r} (it needs {value!r})"
        for name, value in REQUIRED.items()
        if getattr(config, name) != value
    ]
    if config.demand not in DEMANDS:
        refused.append(f"demand={config.demand!r} (it needs one of {', '.join(map(repr, DEMANDS))})")
    quirks = [name for name, on in vars(config.quirks).items() if on] if config.quirks != Quirks() else []
    refused += [f"{name}=True (the published env's quirk)" for name in quirks]
    if refused:
        raise ValueError(f"the array fleet core does not cover {'; '.join(refused)}")
    return config
