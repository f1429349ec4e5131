"""Invariants over random configurations and random actions (hypothesis)."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from masp.envs import shuttle_v0
from masp.envs.shuttle.types import ONBOARD, SERVED, UNRELEASED, WAITING

configs = st.fixed_dictionaries(
    {
        "n_shuttles": st.integers(1, 4),
        "grid_size": st.integers(3, 12),
        "capacity": st.integers(1, 4),
        "demand": st.sampled_from(["paper", "poisson"]),
        "poisson_rate": st.floats(0.05, 1.5),
        "poisson_horizon": st.integers(0, 40),
        "max_wait": st.one_of(st.none(), st.integers(1, 30)),
        "observation": st.sampled_from(["paper", "full"]),
        "guidance": st.sampled_from(["paper", "off"]),
        "reward": st.sampled_from(["paper", "service"]),
        "reward_sharing": st.sampled_from(["individual", "team"]),
        "stay_action": st.booleans(),
        "action_masks": st.booleans(),
        "faithful": st.booleans(),
        "max_cycles": st.integers(1, 120),
    }
)


def _check_world(env, previous_cells, previous_times):
    world = env.world
    cfg = env.config
    assert sum(1 for p in world.passengers if p.status == ONBOARD) == sum(len(s.onboard) for s in world.shuttles)
    seen = set()
    for s in world.shuttles:
        assert len(s.onboard) <= cfg.capacity
        assert 0 <= s.x < cfg.width and 0 <= s.y < cfg.height
        px, py = previous_cells[s.index]
        assert abs(px - s.x) + abs(py - s.y) <= 1
        for p in s.onboard:
            assert p.status == ONBOARD and p.shuttle == s.index and id(p) not in seen
            seen.add(id(p))
    real_waiting = [p for p in world.waiting if p.status == WAITING]
    if not cfg.quirks.duplicate_arrivals:  # the published env lists late arrivals twice
        assert len({id(p) for p in world.waiting}) == len(world.waiting)
        assert len(real_waiting) == len(world.waiting)  # no ghosts
    for p in world.passengers:
        if p.status == WAITING:
            assert p in real_waiting
        if p.status in (ONBOARD, SERVED):
            assert p.request_time < p.pickup_time <= world.t
        if p.status == SERVED:
            assert p.pickup_time < p.dropoff_time <= world.t
            assert p.dropoff_time - p.pickup_time >= p.trip_distance
        if p.status == UNRELEASED:
            assert p.request_time > world.t
        before = previous_times.get(id(p))
        now = (p.pickup_time, p.dropoff_time)
        if before is not None:  # event times are set once and never change
            assert all(b is None or b == n for b, n in zip(before, now))
        previous_times[id(p)] = now


@given(configs, st.integers(0, 2**16), st.integers(0, 2**16))
def test_invariants_hold_under_random_play(kwargs, seed, action_seed):
    env = shuttle_v0.parallel_env(**kwargs)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    previous_times: dict = {}
    total_rewards = dict.fromkeys(env.possible_agents, 0.0)
    infos = {}
    while env.agents:
        for agent in env.agents:
            assert env.observation_space(agent).contains(obs[agent])
        cells = [s.cell for s in env.world.shuttles]
        actions = {a: int(rng.integers(env.config.n_actions)) for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
        for agent, r in rewards.items():
            total_rewards[agent] += r
        assert len(set(terms.values())) == 1 and len(set(truncs.values())) == 1
        _check_world(env, cells, previous_times)
        assert env.state_space.contains(env.state())
    report = infos["shuttle_0"]["episode"]
    for agent in env.possible_agents:
        assert math.isclose(infos[agent]["episode"]["r"], total_rewards[agent], abs_tol=1e-9)
    _check_report(env, report)


def _check_report(env, report):
    world = env.world
    released = [p for p in world.passengers if p.status != UNRELEASED]
    assert len(report["passengers"]) == len(released)
    served = [p for p in report["passengers"] if p["status"] == SERVED]
    m = report["metrics"]
    assert m["served"] == len(served) and m["released"] == len(released)
    assert m["requests"] == len(world.passengers) == m["released"] + m["unreleased"]
    assert m["ended_early"] == (m["unreleased"] > 0)
    still_in = sum(p["status"] in (WAITING, ONBOARD) for p in report["passengers"])
    assert m["served"] + m["abandoned"] + still_in == m["released"]
    assert m["unserved"] == m["requests"] - m["served"] == m["abandoned"] + still_in + m["unreleased"]
    if served:
        waits = [p["pickup_time"] - p["request_time"] for p in served]
        rides = [p["dropoff_time"] - p["pickup_time"] for p in served]
        assert math.isclose(m["mean_wait"], np.mean(waits))
        assert math.isclose(m["mean_in_vehicle"], np.mean(rides))
        assert math.isclose(m["mean_service"], np.mean(waits) + np.mean(rides))
        assert m["end_time"] == max(p["dropoff_time"] for p in served)
    else:
        assert math.isnan(m["mean_wait"]) and m["end_time"] is None
    assert m["distance"] == sum(m["distance_per_shuttle"])
    assert 0.0 <= m["mean_occupancy"] <= env.config.capacity


@given(configs, st.integers(0, 2**16))
def test_same_seed_same_episode(kwargs, seed):
    def play():
        env = shuttle_v0.parallel_env(**kwargs)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        trace = [sorted((a, o.tobytes() if hasattr(o, "tobytes") else repr(o)) for a, o in obs.items())]
        while env.agents:
            actions = {a: int(rng.integers(env.config.n_actions)) for a in env.agents}
            _, rewards, _, _, _ = env.step(actions)
            trace.append((sorted(rewards.items()), [s.cell for s in env.world.shuttles], env.state().tobytes()))
        return trace

    assert play() == play()
