"""Config values the env used to accept silently (rounding, splitting, ignoring, hanging) are errors now,
each a one-line ValueError naming the option; the forms the docs promise are still accepted."""

import pytest

from masp.envs import shuttle_v0
from masp.envs.shuttle import config as config_module
from masp.envs.shuttle import demand as demand_module
from masp.envs.shuttle.config import MAX_EXPECTED_POISSON_REQUESTS, build_config


def req(origin, destination, t=0):
    return {"origin": list(origin), "destination": list(destination), "request_time": t}


SCENARIO = [req((1, 1), (2, 2))]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            {"start_cells": [(1.7, 2.2)]},
            r"env\.start_cells\[0\] must be a pair of integers \(x, y\), got \(1\.7, 2\.2\)",
        ),
        ({"start_cells": ["55"]}, r"env\.start_cells\[0\] must be a pair of integers \(x, y\), got '55'"),
        ({"start_cells": "55"}, "start_cells must be a list"),
        ({"start_cells": 5}, "start_cells must be a list"),
        ({"start_cells": [(True, 2)]}, r"start_cells\[0\]"),
        ({"start_cells": [(1, 2, 3)]}, r"start_cells\[0\]"),
        ({"grid_size": None}, "grid_size must be an int or a"),
        ({"grid_size": 10.0}, "grid_size must be an int or a"),
        ({"grid_size": "10"}, "grid_size must be an int or a"),
        ({"grid_size": (10.0, 10)}, "grid_size must be a pair of integers >= 2"),
        ({"grid_size": True}, "grid_size"),
        ({"start_headings": "north"}, "start_headings must be a list"),
        ({"start_headings": [0]}, r"start_headings\[0\] must be one of .*, got 0"),
        ({"capacity": 2.0}, "capacity must be an integer"),
        ({"capacity": True}, "capacity must be an integer"),
        ({"capacity": "6"}, "capacity must be an integer"),
        ({"max_cycles": 500.0}, "max_cycles must be an integer"),
        ({"n_shuttles": True}, "n_shuttles must be an integer"),
        ({"max_wait": 3.5}, "max_wait must be an integer"),
        ({"poisson_rate": True}, "poisson_rate must be a finite number"),
        ({"poisson_rate": "0.3"}, "poisson_rate must be a finite number"),
        ({"poisson_rate": float("nan")}, "poisson_rate must be a finite number"),
        ({"poisson_rate": float("inf"), "poisson_horizon": 0}, "poisson_rate must be a finite number"),
        ({"service_reward_scale": True}, "service_reward_scale must be a finite number"),
        ({"service_reward_scale": float("inf")}, "service_reward_scale must be a finite number"),
        ({"action_masks": "yes"}, "action_masks must be True or False"),
        ({"stay_action": 1}, "stay_action must be True or False"),
        ({"scenario": SCENARIO, "demand": "poisson"}, "a scenario is given but demand='poisson'"),
        ({"scenario": SCENARIO, "demand": "paper"}, "a scenario is given but demand='paper'"),
        ({"demand": "poisson", "poisson_rate": 1e9}, r"poisson_rate \* poisson_horizon = 1e\+11 requests"),
        ({"demand": "poisson", "poisson_horizon": 10**9, "poisson_rate": 0.0}, "poisson_horizon must be an integer in"),
        ({"total_requests": 10**9}, "total_requests must be an integer in"),
    ],
)
def test_leniently_accepted_values_are_now_errors_naming_the_option(kwargs, message):
    with pytest.raises(ValueError, match=message) as error:
        shuttle_v0.parallel_env(**kwargs)
    assert "\n" not in str(error.value)


def test_the_documented_forms_are_still_accepted():
    cfg = build_config(n_shuttles=2, grid_size=[8, 6], start_cells=[[1, 2], (3, 4)], start_headings=("east", "south"))
    assert cfg.grid_size == (8, 6) and cfg.start_cells == ((1, 2), (3, 4))
    assert cfg.shuttle_starts() == [((1, 2), 1), ((3, 4), 2)]
    assert build_config(grid_size=7).grid_size == (7, 7)
    assert build_config(scenario=SCENARIO).demand == "scenario"  # a scenario alone picks its demand
    assert build_config(scenario=SCENARIO, demand="scenario").demand == "scenario"
    assert build_config(demand="poisson", poisson_rate=1, poisson_horizon=MAX_EXPECTED_POISSON_REQUESTS - 3)


def test_the_poisson_bound_counts_the_initial_requests_and_names_the_cap():
    with pytest.raises(ValueError, match=f"more than the {MAX_EXPECTED_POISSON_REQUESTS} allowed"):
        build_config(demand="poisson", poisson_rate=1, poisson_horizon=MAX_EXPECTED_POISSON_REQUESTS - 2)


def test_a_poisson_draw_keeps_at_most_max_requests(monkeypatch):
    monkeypatch.setattr(demand_module, "MAX_REQUESTS", 7)
    env = shuttle_v0.parallel_env(demand="poisson", poisson_rate=2.0, poisson_horizon=20)
    env.reset(seed=0)
    times = [p.request_time for p in env.world.passengers]
    assert len(times) == 7 and times[:3] == [0, 0, 0] and times == sorted(times)
    assert config_module.MAX_REQUESTS == 10_000  # the real cap is untouched


@pytest.mark.parametrize("late", [500, 900])
def test_a_scenario_request_made_at_or_after_max_cycles_is_rejected_by_name(late):
    scenario = [req((1, 1), (2, 2)), req((3, 3), (4, 4), t=late)]
    with pytest.raises(ValueError, match=f"scenario request 1 request_time {late} must be < max_cycles=500"):
        shuttle_v0.parallel_env(scenario=scenario)
    env = shuttle_v0.parallel_env()
    with pytest.raises(ValueError, match=f"scenario request 1 request_time {late} must be < max_cycles=500"):
        env.reset(seed=0, options={"scenario": scenario})
    shuttle_v0.parallel_env(scenario=scenario, max_cycles=late + 1)  # in time for a longer episode
