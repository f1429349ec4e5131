"""Config values the env used to accept silently (rounding, splitting, ignoring, hanging) are errors now,
each a one-line ValueError naming the option; the forms the docs promise are still accepted."""

import doctest

import numpy as np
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
    assert config_module.MAX_REQUESTS == 100_000  # the real cap is untouched


def test_a_scenario_of_numpy_integers_plays_as_one_of_python_ints():
    plain = [{"origin": (1, 2), "destination": [3, 4], "request_time": 5, "max_wait": 9}]
    numpy = [
        {
            "origin": np.array([1, 2]),
            "destination": [np.int64(3), np.int32(4)],
            "request_time": np.int64(5),
            "max_wait": np.uint8(9),
        }
    ]
    worlds = []
    for scenario in (plain, numpy):
        env = shuttle_v0.parallel_env(max_cycles=20)
        env.reset(seed=0, options={"scenario": scenario})
        worlds.append([(p.origin, p.destination, p.request_time, p.max_wait) for p in env.world.passengers])
    assert worlds[0] == worlds[1] == [((1, 2), (3, 4), 5, 9)]
    assert all(type(v) is int for v in (*worlds[1][0][0], *worlds[1][0][1], *worlds[1][0][2:]))
    with pytest.raises(ValueError, match=r"^scenario request 0 origin must be a pair of integers, got \(1\.0, 2\)$"):
        env.reset(seed=0, options={"scenario": [{**plain[0], "origin": (1.0, 2)}]})


@pytest.mark.parametrize("late", [500, 900])
def test_a_scenario_request_made_at_or_after_max_cycles_is_rejected_by_name(late):
    scenario = [req((1, 1), (2, 2)), req((3, 3), (4, 4), t=late)]
    with pytest.raises(ValueError, match=f"scenario request 1 request_time {late} must be < max_cycles=500"):
        shuttle_v0.parallel_env(scenario=scenario)
    env = shuttle_v0.parallel_env()
    with pytest.raises(ValueError, match=f"scenario request 1 request_time {late} must be < max_cycles=500"):
        env.reset(seed=0, options={"scenario": scenario})
    shuttle_v0.parallel_env(scenario=scenario, max_cycles=late + 1)  # in time for a longer episode


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_shuttles": 1_000_000}, "env.n_shuttles must be an integer in [1, 4096] (masp's limit on shuttles"),
        ({"max_waiting_observed": 10**9}, "env.max_waiting_observed must be an integer in [1, 1024]"),
        ({"max_onboard_observed": 10**9}, "env.max_onboard_observed must be an integer in [1, 1024]"),
        ({"other_onboard_observed": 10**9}, "env.other_onboard_observed must be an integer in [0, 1024]"),
        ({"state_future_requests": 10**9}, "env.state_future_requests must be an integer in [0, 10000]"),
        ({"grid_size": 5000}, "env.grid_size must be a pair of integers in [2, 1024] (masp's limit on cells"),
        ({"grid_size": (10, 5000)}, "env.grid_size must be a pair of integers in [2, 1024]"),
        ({"capacity": 10**6}, "env.capacity must be an integer in [1, 1024] (masp's limit on passengers"),
        ({"max_cycles": 10**9}, "env.max_cycles must be an integer in [1, 1000000] (masp's limit on steps"),
        ({"request_interval": 10**9}, "env.request_interval must be an integer in [1, 1000000]"),
        ({"max_wait": 10**9}, "env.max_wait must be an integer in [1, 1000000]"),
        ({"max_ride": 10**9}, "env.max_ride must be an integer in [1, 1000000]"),
        ({"scenario": SCENARIO * 10_001}, "env.scenario must hold at most 10000 requests"),
    ],
)
def test_every_size_has_a_bound_named_in_the_error(kwargs, message):
    with pytest.raises(ValueError) as error:
        build_config(**kwargs)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_what_the_sizes_allocate_together_is_estimated_before_the_env_is_built():
    fleet = {"task": "fleet_n4", "start_cells": None, "n_shuttles": 2000, "other_onboard_observed": 64}
    with pytest.raises(ValueError) as error:
        shuttle_v0.parallel_env(**fleet)
    assert str(error.value).startswith("env.n_shuttles=2000, env.max_waiting_observed=6, env.max_onboard_observed=4, ")
    assert "one step's observations and state would take about 8.71 GiB, more than masp's limit of 2 GiB" in str(
        error.value
    )
    build_config(**{**fleet, "n_shuttles": 200})  # a city-scale fleet fits
    build_config(n_shuttles=4096)  # the largest fleet, paper observation


def test_numpy_numbers_are_taken_as_python_ones_and_kept_so():
    cfg = build_config(
        n_shuttles=np.int64(2), grid_size=np.int32(12), capacity=np.int64(3), poisson_rate=np.float32(0.5)
    )
    assert (cfg.n_shuttles, cfg.grid_size, cfg.capacity, cfg.poisson_rate) == (2, (12, 12), 3, 0.5)
    assert type(cfg.n_shuttles) is int and type(cfg.grid_size[0]) is int and type(cfg.poisson_rate) is float
    env = shuttle_v0.parallel_env(n_shuttles=np.int64(2), start_cells=[[np.int64(1), 2], (3, np.int64(4))])
    assert env.config.start_cells == ((1, 2), (3, 4))
    scenario = [{"origin": np.array([1, 1]).tolist(), "destination": [np.int64(2), 2], "request_time": np.int64(0)}]
    env.reset(seed=np.int64(3), options={"scenario": scenario})
    assert [p.destination for p in env.world.passengers] == [(2, 2)]


@pytest.mark.parametrize("seed", [-1, 1.5, "7", True])
def test_a_bad_reset_seed_is_one_line_naming_seed(seed):
    env = shuttle_v0.parallel_env()
    with pytest.raises(ValueError) as error:
        env.reset(seed=seed)
    assert str(error.value) == f"seed must be None or an integer >= 0, got {seed!r}"


def test_reset_refuses_an_option_it_does_not_know():
    env = shuttle_v0.parallel_env()
    with pytest.raises(ValueError) as error:
        env.reset(seed=0, options={"scenaro": SCENARIO})  # the typo would have played the configured demand
    assert str(error.value) == "unknown reset option(s): scenaro"
    with pytest.raises(ValueError, match="reset options must be a mapping of options"):
        env.reset(seed=0, options=[("scenario", SCENARIO)])
    with pytest.raises(ValueError, match=r"options\['scenario'\] must hold at most 10000 requests"):
        env.reset(seed=0, options={"scenario": SCENARIO * 10_001})
    env.reset(seed=0, options={"scenario": SCENARIO})
    assert len(env.world.passengers) == 1
    env.reset(seed=0, options={})  # the configured demand
    assert len(env.world.passengers) == 6  # the paper schedule, all made at reset


def test_build_configs_docstring_examples_run():
    results = doctest.testmod(config_module, verbose=False)
    assert results.attempted >= 2 and results.failed == 0
    assert "fleet_n4" in config_module.build_config.__doc__
