"""Online baselines drive the real env with its heading rules and serve everyone; none beats the
perfect-information bound; the guided policy is the published reference policy."""

import json
from collections import deque

import pytest

from masp.algos.cloning.recording import make_expert
from masp.algos.planners.guided import GuidedPolicy
from masp.algos.planners.heuristics import DROPOFF, PICKUP, NearestPolicy, Stop, WaitAwarePolicy, nearest_score
from masp.algos.planners.insertion import InsertionDispatcher, ReinsertionDispatcher, route_cost
from masp.data import REFERENCE_TRACES
from masp.envs import shuttle_v0
from masp.envs.shuttle.steering import steps_to_reach
from masp.envs.shuttle.types import Passenger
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


ENV_OPTIONS = [dict(faithful=True), dict(), dict(guidance="off"), dict(guidance="off", stay_action=True)]


@pytest.mark.parametrize(
    "env_kwargs, make",
    [
        (options, make)
        for options in ENV_OPTIONS
        for make in PLANNERS + [GuidedPolicy]
        if not (make is GuidedPolicy and options.get("guidance") == "off")  # it follows the guidance
    ],
)
def test_every_online_policy_serves_all_six_passengers(env_kwargs, make):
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
    kwargs = dict(
        n_shuttles=4,
        grid_size=15,
        demand="poisson",
        poisson_rate=0.3,
        poisson_horizon=100,
        guidance="off",
        stay_action=True,
        capacity=3,
        max_cycles=400,
    )
    for method in ("dispatch", "reinsert", "reinsert_6", "nearest", "wait_aware"):
        rows = evaluate([method], kwargs, episodes_from_seeds(5), progress=False)
        for r in rows:
            assert r["served"] == r["requests"] > 0, r


BUSY_PAIR = dict(n_shuttles=2, grid_size=10, demand="poisson", poisson_rate=0.5, poisson_horizon=40)


@pytest.mark.parametrize(
    "expert, kwargs, markov",
    [
        ("reinsert", BUSY_PAIR, True),
        ("reinsert_6", BUSY_PAIR, True),
        ("rolling_exact", dict(preset="paper"), True),
        ("lookahead_exact", dict(preset="paper"), True),
        ("lookahead_insert", BUSY_PAIR, True),
        ("dispatch", BUSY_PAIR, False),  # keeps the routes it made: a fresh one plans differently
    ],
)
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
        costs = [
            sum(route_cost(s.cell, world.t, r, len(s.onboard), cap) for s, r in zip(world.shuttles, p.routes))
            for p in (single, several)
        ]
        assert costs[1] <= costs[0]
        cheaper += costs[1] < costs[0]
        obs, _, _, _, infos = env.step(actions)
    assert cheaper > 0


def test_insertion_orders_must_be_positive():
    with pytest.raises(ValueError, match="orders"):
        ReinsertionDispatcher(orders=0)


def passenger(index: int, origin, destination, request_time: int = 0) -> Passenger:
    return Passenger(index, origin, destination, request_time)


def test_route_cost_is_the_sum_of_drop_off_times_and_respects_capacity_exactly():
    a, b = passenger(0, (2, 0), (4, 0)), passenger(1, (0, 3), (0, 5))
    # from (0, 0) at t = 10: pick a at 12, drop a at 14, pick b at 21, drop b at 23
    route = [Stop(a, PICKUP), Stop(a, DROPOFF), Stop(b, PICKUP), Stop(b, DROPOFF)]
    assert route_cost((0, 0), 10, route, onboard=0, capacity=1) == 14 + 23
    both_aboard = [Stop(a, PICKUP), Stop(b, PICKUP), Stop(a, DROPOFF), Stop(b, DROPOFF)]
    assert route_cost((0, 0), 10, both_aboard, onboard=0, capacity=2) is not None  # a load of 2 fits 2 seats
    assert route_cost((0, 0), 10, both_aboard, onboard=0, capacity=1) is None  # and not 1
    assert route_cost((0, 0), 10, both_aboard, onboard=1, capacity=3) is not None  # 1 aboard + 2 = 3 seats
    assert route_cost((0, 0), 10, both_aboard, onboard=1, capacity=2) is None


def test_dispatchers_plan_within_capacity_at_two_seats():
    """Every plan the insertion planners make, step by step, keeps the load within 2 seats, and the env
    (which boards only into free seats) never sees a load over 2."""
    env = shuttle_v0.parallel_env(
        n_shuttles=1,
        capacity=2,
        guidance="off",
        demand="poisson",
        poisson_rate=0.3,
        poisson_horizon=60,
        initial_requests=4,
    )
    for make in (InsertionDispatcher, ReinsertionDispatcher):
        policy = make()
        obs, infos = env.reset(seed=3)
        policy.reset(env, 3)
        while env.agents:
            actions = policy.act(obs, infos)  # plans (and re-plans) on the state before this step
            shuttle = env.world.shuttles[0]
            load = len(shuttle.onboard)
            for stop in policy.routes[0]:
                load += 1 if stop.kind == PICKUP else -1
                assert load <= 2, (make.__name__, env.world.t)
            obs, _, _, _, infos = env.step(actions)
            assert len(env.world.shuttles[0].onboard) <= 2
        assert infos["shuttle_0"]["episode"]["metrics"]["served"] > 0


def test_nearest_heads_for_the_nearest_stop_ties_to_drop_offs_then_to_the_older_request():
    env = shuttle_v0.parallel_env(
        guidance="off",
        demand="scenario",
        scenario=[
            {"origin": [5, 8], "destination": [9, 9], "request_time": 0},  # P1: 3 steps north of (5, 5)
            {"origin": [8, 5], "destination": [0, 0], "request_time": 0},  # P2: 3 steps east, the same distance
            {"origin": [2, 5], "destination": [0, 9], "request_time": 0},  # P3: 3 steps west, the same distance
            {"origin": [5, 7], "destination": [9, 0], "request_time": 30},  # P4: nearer, but not yet made
        ],
    )
    policy = NearestPolicy()
    env.reset(seed=0)
    policy.reset(env, 0)
    assert policy.targets() == [(5, 8)]  # three pickups 3 away: the oldest request, P1

    world = env.world
    p1, p2 = world.passengers[0], world.passengers[1]

    def score(stop):  # from the shuttle's cell (5, 5), the distance by the world's travel
        return nearest_score(0, world.travel.time((5, 5), stop.cell), stop)

    scores = sorted([score(Stop(p2, PICKUP)), score(Stop(p1, PICKUP))])
    assert scores[0][-1] == 0  # the generation order breaks the tie
    aboard = passenger(7, (5, 5), (5, 2))  # its drop-off is 3 away too
    assert min([score(Stop(p1, PICKUP)), score(Stop(aboard, DROPOFF))]) == score(Stop(aboard, DROPOFF))
    assert score(Stop(p1, PICKUP)) < score(Stop(p2, DROPOFF))  # nearer wins
