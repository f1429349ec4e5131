"""Look-ahead planners sample futures from the env's demand model only, plan them, and act on them: they
serve everyone, act on the present state only, and use a future they can foresee."""

import numpy as np
import pytest

from masp.algos.planners.heuristics import PICKUP, Stop
from masp.algos.planners.insertion import route_cost
from masp.algos.planners.registry import PLANNERS, make_planner
from masp.core.episode import play_episode
from masp.envs import shuttle_v0
from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.demand import paper_request_times, sample_future
from masp.envs.shuttle.types import Passenger
from masp.eval import episodes_from_seeds, evaluate
from masp.eval.methods import MethodSpec


def test_paper_demand_futures_keep_the_schedule_and_draw_fresh_trips():
    config = build_config(preset="paper")
    schedule = paper_request_times(config.initial_requests, config.request_interval, config.total_requests)
    future = sample_future(config, t=5, released=3, horizon=20, draw=0)
    assert [p.request_time for p in future] == [r for r in schedule[3:] if r <= 25] == [10, 20]
    assert [p.index for p in future] == [3, 4]
    draws = [sample_future(config, 5, 3, 20, draw) for draw in range(20)]
    trips = {tuple((p.origin, p.destination) for p in d) for d in draws}
    assert len(trips) == 20  # every draw its own trips, none read from an episode
    assert all(p.origin != p.destination for d in draws for p in d)
    assert sample_future(config, 30, 6, 20, 0) == []  # all six made: nothing left to come


def test_a_draw_is_the_same_future_whenever_it_is_asked():
    config = build_config(demand="poisson", poisson_rate=0.7, poisson_horizon=50)
    early = sample_future(config, t=3, released=5, horizon=10, draw=4)
    later = sample_future(config, t=6, released=7, horizon=7, draw=4)
    key = [(p.request_time, p.origin, p.destination) for p in early if p.request_time > 6]
    assert key == [(p.request_time, p.origin, p.destination) for p in later]
    assert sample_future(config, 3, 5, 10, 5) != early


def test_poisson_futures_have_the_configured_rate_and_end_with_the_demand():
    config = build_config(demand="poisson", poisson_rate=0.4, poisson_horizon=30)
    counts = [len(sample_future(config, t=10, released=0, horizon=10, draw=d)) for d in range(2000)]
    assert np.mean(counts) == pytest.approx(4.0, abs=0.2)
    assert all(p.request_time <= 30 for d in range(50) for p in sample_future(config, 25, 0, 10, d))
    assert sample_future(config, 30, 0, 10, 0) == []


def test_a_request_not_made_yet_boards_from_the_step_after_it_is_made():
    later = Passenger(0, (2, 0), (4, 0), request_time=6)  # status "unreleased"
    stops = [Stop(later, PICKUP), Stop(later, "dropoff")]
    assert route_cost((0, 0), 0, stops, 0, 4) == 7 + 2  # waits at the origin until t = 7
    later.status = "waiting"  # the same stops once it is made
    assert route_cost((0, 0), 0, stops, 0, 4) == 4
    # facing away from the first stop (west, heading 3), the shuttle needs a U-turn: two more steps
    assert route_cost((0, 0), 0, stops, 0, 4, heading=3) == 6


@pytest.mark.parametrize("rule", ["consensus", "expectation"])
def test_the_single_shuttle_look_ahead_serves_all_six_and_never_beats_the_bound(rule):
    specs = [MethodSpec("lookahead_exact", {"scenarios": 4, "rule": rule}), "exact_bound"]
    rows = evaluate(specs, {"task": "corrected"}, episodes_from_seeds(12), progress=False)
    bound = {r["episode"]: r["mean_service"] for r in rows if r["method"] == "exact_bound"}
    assert len(rows) == 24
    for r in rows:
        assert r["served"] == 6, r
        assert r["mean_service"] >= bound[r["episode"]] - 1e-9, r


def test_the_fleet_look_ahead_serves_every_request():
    kwargs = dict(n_shuttles=3, grid_size=10, demand="poisson", poisson_rate=0.4, poisson_horizon=40, capacity=3)
    kwargs.update(max_cycles=300, observation="full", stay_action=True, guidance="off")
    for action_mode in ("turn", "stop"):
        env = shuttle_v0.parallel_env(**kwargs, action_mode=action_mode)
        for seed in range(3):
            result = play_episode(env, make_planner("lookahead_insert", scenarios=3), seed=seed)
            metrics = result.report["metrics"]
            assert metrics["served"] == metrics["requests"] > 10, (action_mode, seed, metrics)


def test_a_foreseeable_request_is_met_where_it_appears():
    """With an explicit scenario the future is known: the look-ahead waits at the far corner a late
    request will appear in; the myopic re-planner only sets off once it appears, 6 cells away."""
    scenario = [
        {"origin": [5, 6], "destination": [5, 7], "request_time": 0},
        {"origin": [9, 9], "destination": [9, 8], "request_time": 8},
    ]
    env = shuttle_v0.parallel_env(preset="paper", demand="scenario", scenario=scenario, **PLANNERS["rolling_exact"].env)
    waits = {}
    for name in ("rolling_exact", "lookahead_exact"):
        play_episode(env, make_planner(name), seed=0)
        late = env.world.passengers[1]
        waits[name] = late.pickup_time - late.request_time
    assert waits["lookahead_exact"] == 1  # there when it appears: it boards at the next step
    assert waits["rolling_exact"] >= 6


@pytest.mark.parametrize("options", [{"scenarios": 0}, {"horizon": 2.5}, {"rule": "vote"}])
def test_bad_look_ahead_options_are_refused_by_name(options):
    with pytest.raises(ValueError, match=next(iter(options))):
        make_planner("lookahead_insert", **options)
