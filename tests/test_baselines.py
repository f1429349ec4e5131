"""Online baselines drive the real env with its heading rules and serve everyone; none beats the
perfect-information bound; the guided policy is the published reference policy."""

import json
from collections import deque

import pytest

from masp.algos.baselines import (
    InsertionDispatcher,
    NearestPolicy,
    ReinsertionDispatcher,
    WaitAwarePolicy,
    route_cost,
)
from masp.algos.demonstrations import make_expert
from masp.algos.policy import GuidedPolicy
from masp.data import REFERENCE_TRACES
from masp.envs import shuttle_v0
from masp.envs.shuttle.steering import steps_to_reach
from masp.eval import episodes_from_seeds, evaluate

PLANNERS = [NearestPolicy, WaitAwarePolicy, InsertionDispatcher, ReinsertionDispatcher]


def play(env, policy, seed):
    obs, infos = env.reset(seed=seed)
    policy.reset(env, seed)
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
    return infos["shuttle_0"]["episode"]["metrics"]


def test_guided_policy_chooses_the_recorded_actions_of_the_reference_traces():
    traces = json.loads(REFERENCE_TRACES.read_text())["episodes"]
    env = shuttle_v0.parallel_env(faithful=True)
    policy = GuidedPolicy()
    for ep in traces:
        obs, infos = env.reset(seed=ep["seed"])
        policy.reset(env, ep["seed"])
        for rec in ep["steps"]:
            action = policy.act(obs, infos)["shuttle_0"]
            if ep["policy"] == "guided":
                assert action == rec["a"], (ep["seed"], rec["t"])
            obs, _, _, _, infos = env.step({"shuttle_0": rec["a"]})


@pytest.mark.parametrize("env_kwargs", [dict(faithful=True), dict(), dict(guidance="off"),
                                        dict(guidance="off", stay_action=True)])
@pytest.mark.parametrize("make", PLANNERS + [GuidedPolicy])
def test_every_online_policy_serves_all_six_passengers(env_kwargs, make):
    if make is GuidedPolicy and env_kwargs.get("guidance") == "off":
        pytest.skip("the guided policy needs the guidance")
    env = shuttle_v0.parallel_env(**env_kwargs)
    for seed in range(150):
        metrics = play(env, make(), seed)
        assert metrics["served"] == 6, (seed, metrics)


def test_no_online_policy_beats_the_perfect_information_bound():
    methods = ["nearest", "wait_aware", "dispatch", "rolling_exact", "guided", "exact_bound"]
    rows = evaluate(methods, {"preset": "paper"}, episodes_from_seeds(60), progress=False)
    bound = {r["episode"]: r["mean_service"] for r in rows if r["method"] == "exact_bound"}
    for r in rows:
        assert r["mean_service"] >= bound[r["episode"]] - 1e-9, r


def _bfs_steps(cell, heading, target, size):
    """Shortest number of heading actions on an open grid, by BFS over (cell, heading)."""
    moves = ((0, 1), (1, 0), (0, -1), (-1, 0))
    start = (cell, heading)
    dist = {start: 0}
    queue = deque([start])
    while queue:
        (c, h) = state = queue.popleft()
        if c == target:
            return dist[state]
        for turn in (0, -1, 1):
            nh = (h + turn) % 4
            nx, ny = c[0] + moves[nh][0], c[1] + moves[nh][1]
            nxt = ((nx, ny), nh) if 0 <= nx < size and 0 <= ny < size else (c, nh)
            if nxt not in dist:
                dist[nxt] = dist[state] + 1
                queue.append(nxt)
    raise AssertionError("unreachable")


def test_steps_to_reach_matches_search_away_from_the_edges():
    size = 15
    for cx, cy in [(7, 7), (6, 8)]:
        for heading in range(4):
            for tx in range(3, 12):
                for ty in range(3, 12):
                    assert steps_to_reach((cx, cy), heading, (tx, ty)) == _bfs_steps((cx, cy), heading, (tx, ty), size)


def test_fleet_planners_serve_every_request():
    kwargs = dict(n_shuttles=4, grid_size=15, demand="poisson", poisson_rate=0.3, poisson_horizon=100,
                  guidance="off", stay_action=True, capacity=3, max_cycles=400)
    for method in ("dispatch", "reinsert", "reinsert_6", "nearest", "wait_aware"):
        rows = evaluate([method], kwargs, episodes_from_seeds(5), progress=False)
        for r in rows:
            assert r["served"] == r["requests"] > 0, r


BUSY_PAIR = dict(n_shuttles=2, grid_size=10, demand="poisson", poisson_rate=0.5, poisson_horizon=40)


@pytest.mark.parametrize("expert, kwargs, markov", [
    ("reinsert", BUSY_PAIR, True),
    ("reinsert_6", BUSY_PAIR, True),
    ("rolling_exact", dict(preset="paper"), True),
    ("dispatch", BUSY_PAIR, False),  # keeps the routes it made: a fresh one plans differently
])
def test_markov_experts_act_on_the_present_state_only(expert, kwargs, markov):
    """A planner started fresh in the middle of an episode picks the actions the one that drove all
    along picks: what DAgger needs from an expert that labels states a learner visited."""
    env = shuttle_v0.parallel_env(**kwargs, guidance="off", stay_action=True)
    driver = make_expert(expert)
    obs, infos = env.reset(seed=1)
    driver.reset(env, 1)
    steps = disagreements = 0
    while env.agents:
        actions = driver.act(obs, infos)
        fresh = make_expert(expert)
        fresh.reset(env, 1)
        disagreements += fresh.act(obs, infos) != actions
        obs, _, _, _, infos = env.step(actions)
        steps += 1
    assert steps > 20
    assert (disagreements == 0) == markov, disagreements


def test_more_insertion_orders_never_make_a_costlier_plan():
    """Each step keeps the cheapest of the orders tried, and the oldest-first order is one of them."""
    env = shuttle_v0.parallel_env(**BUSY_PAIR, guidance="off", stay_action=True)
    single, several = ReinsertionDispatcher(), ReinsertionDispatcher(orders=6)
    obs, infos = env.reset(seed=2)
    for planner in (single, several):
        planner.reset(env, 2)
    cheaper = 0
    while env.agents:
        actions = several.act(obs, infos)
        single.act(obs, infos)
        world, cap = env.world, env.config.capacity
        costs = [sum(route_cost(s.cell, world.t, r, len(s.onboard), cap) for s, r in zip(world.shuttles, p.routes))
                 for p in (single, several)]
        assert costs[1] <= costs[0]
        cheaper += costs[1] < costs[0]
        obs, _, _, _, infos = env.step(actions)
    assert cheaper > 0


def test_insertion_orders_must_be_positive():
    with pytest.raises(ValueError, match="orders"):
        ReinsertionDispatcher(orders=0)
