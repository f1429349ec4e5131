"""The faithful paper env replays the published env's recorded traces exactly."""

import json

import numpy as np
import pytest

from masp.data import REFERENCE_TRACES
from masp.envs import ShuttleGymEnv, shuttle_v0
from masp.envs.shuttle.config import HEADINGS
from masp.envs.shuttle.types import FORWARD

TRACES = json.loads(REFERENCE_TRACES.read_text())["episodes"]


def replay(env, step_fn):
    """Play every recorded episode back to back in one instance; return the first mismatch or None."""
    for ep in TRACES:
        obs = env_reset(env, ep["seed"])
        np.testing.assert_allclose(obs, ep["reset_obs"], atol=1e-6)
        for rec in ep["steps"]:
            shuttle = env_world(env).shuttles[0]
            allowed = {
                HEADINGS[h]: shuttle.guidance.allows(shuttle.x + dx, shuttle.y + dy)
                for h, (dx, dy) in enumerate(FORWARD)
            }
            obs, reward, term, trunc = step_fn(env, rec["a"])
            shuttle = env_world(env).shuttles[0]
            got = {
                "obs": obs,
                "r": reward,
                "term": term,
                "pos": [shuttle.x, shuttle.y],
                "ori": HEADINGS[shuttle.heading],
                "allowed": allowed,
            }
            assert np.allclose(got["obs"], rec["obs"], atol=1e-6), (ep["seed"], rec["t"], got, rec)
            assert abs(reward - rec["r"]) <= 1e-9, (ep["seed"], rec["t"], reward, rec["r"])
            assert term == rec["term"] and not trunc, (ep["seed"], rec["t"])
            assert got["pos"] == rec["pos"] and got["ori"] == rec["ori"], (ep["seed"], rec["t"], got)
            assert allowed == rec["allowed_before"], (ep["seed"], rec["t"])
        assert env_world(env).t == ep["final_time"]


def env_reset(env, seed):
    if isinstance(env, ShuttleGymEnv):
        return env.reset(seed=seed)[0]
    return env.reset(seed=seed)[0]["shuttle_0"]


def env_world(env):
    return env.parallel.world if isinstance(env, ShuttleGymEnv) else env.world


def parallel_step(env, action):
    obs, rew, term, trunc, _ = env.step({"shuttle_0": action})
    return obs["shuttle_0"], rew["shuttle_0"], term["shuttle_0"], trunc["shuttle_0"]


def gym_step(env, action):
    obs, rew, term, trunc, _ = env.step(np.array(action))  # SB3 passes 0-d arrays
    return obs, rew, term, trunc


def test_parallel_env_replays_reference_traces():
    replay(shuttle_v0.parallel_env(preset="paper", faithful=True), parallel_step)


def test_gym_view_replays_reference_traces():
    replay(ShuttleGymEnv(preset="paper", faithful=True), gym_step)


def test_returns_and_passenger_times_match_traces():
    env = shuttle_v0.parallel_env(preset="paper", faithful=True)
    for ep in TRACES:
        env.reset(seed=ep["seed"])
        for rec in ep["steps"]:
            *_, infos = env.step({"shuttle_0": rec["a"]})
        report = infos["shuttle_0"]["episode"]
        assert report["r"] == pytest.approx(ep["return"], abs=1e-9)
        got = {
            p["name"]: (p["origin"], p["destination"], p["request_time"], p["pickup_time"], p["dropoff_time"])
            for p in report["passengers"]
        }
        for p in ep["passengers"]:
            assert got[p["name"]] == (
                p["origin"],
                p["destination"],
                p["request_time"],
                p["pickup_time"],
                p["dropoff_time"],
            )


def test_a_fresh_instance_starts_unrestricted_and_later_episodes_inherit_the_blocked_set():
    env = shuttle_v0.parallel_env(preset="paper", faithful=True)
    env.reset(seed=0)
    assert env.world.shuttles[0].guidance.unrestricted
    for rec in TRACES[0]["steps"]:
        env.step({"shuttle_0": rec["a"]})
    last = env.world.shuttles[0].guidance
    env.reset(seed=1)
    assert env.world.shuttles[0].guidance is last
    fixed = shuttle_v0.parallel_env(preset="paper")
    fixed.reset(seed=1)
    assert not fixed.world.shuttles[0].guidance.unrestricted
    assert fixed.world.shuttles[0].guidance.rects  # computed for the start cell
