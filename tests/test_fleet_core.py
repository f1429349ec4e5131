"""The array fleet core (masp/envs/fleet) against the per-object env (masp/envs/shuttle): its motion table, its
demand draws, and whole episodes step for step (observations, masks, state(), rewards, terminations,
truncations, episode metrics) on every fleet task; its invariants on random configs; its face's refusals.
``benchmarks/fleet_core_equality.py`` plays thousands of episodes the same way."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from masp.envs import shuttle_v0
from masp.envs.fleet import dynamics
from masp.envs.fleet.compare import Mismatch, choose, play_both
from masp.envs.fleet.demand import draw_trips, request_times
from masp.envs.fleet.motion import grid_motion
from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.demand import generate_demand
from masp.envs.shuttle.dynamics import move
from masp.envs.shuttle.steering import steer
from masp.envs.shuttle.types import Shuttle

FLEET_TASKS = ("fleet_n2", "fleet_n4", "fleet_n8", "fleet_n16")


# -- the parts ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("size", [(2, 2), (3, 5), (6, 4)])
def test_the_motion_table_is_the_steering_rule_and_the_move_on_every_pair(size):
    w, h = size
    config = build_config(task="fleet_n4", grid_size=size, start_cells=None)
    table = grid_motion(w, h).next_position
    for position in range(w * h * 4):
        cell, heading = divmod(position, 4)
        for target in range(w * h):
            shuttle = Shuttle(0, cell % w, cell // w, heading)
            move(shuttle, steer(shuttle, (target % w, target // w), config), w, h)
            assert table[position, target] == (shuttle.x + w * shuttle.y) * 4 + shuttle.heading


def test_the_motion_table_holds_hand_worked_steps():
    table = grid_motion(10, 10).next_position
    north_at_5_5, east_at_5_5, south_at_5_5 = (5 + 50) * 4, (5 + 50) * 4 + 1, (5 + 50) * 4 + 2
    assert table[north_at_5_5, 5 + 90] == (5 + 60) * 4  # straight ahead: forward
    assert table[north_at_5_5, 55] == north_at_5_5  # arrived: stays
    assert table[east_at_5_5, 5 + 10] == (5 + 40) * 4 + 2  # target behind-left (south): turns right, moves
    assert table[north_at_5_5, 5 + 10] == (4 + 50) * 4 + 3  # straight behind: no U-turn, left first on the tie
    corner_facing_south = (0 + 0) * 4 + 2
    assert table[corner_facing_south, 0 + 90] == 1 * 4 + 1  # forward and right leave the grid: left (east)
    assert table[south_at_5_5, 5 + 90] == (6 + 50) * 4 + 1  # straight behind, facing south: left (east) first


@pytest.mark.parametrize("task", FLEET_TASKS)
def test_the_bulk_demand_draws_what_the_per_object_env_draws_and_leaves_the_generator_where_it_does(task):
    for options in ({}, {"grid_size": 2, "start_cells": None}):  # 2 x 2: a destination often repeats its origin
        config = build_config(task=task, **options)
        w = config.width
        for seed in range(20):
            ours, theirs = np.random.default_rng(seed), np.random.default_rng(seed)
            passengers = generate_demand(config, theirs)
            times = request_times(config, ours)
            origins, destinations = draw_trips(ours, len(times), w, config.height)
            assert times.tolist() == [p.request_time for p in passengers]
            assert origins.tolist() == [p.origin[0] + w * p.origin[1] for p in passengers]
            assert destinations.tolist() == [p.destination[0] + w * p.destination[1] for p in passengers]
            assert ours.integers(0, 2**62) == theirs.integers(0, 2**62)


# -- whole episodes --------------------------------------------------------------------------------
@pytest.mark.parametrize("task", FLEET_TASKS)
def test_every_fleet_task_plays_as_the_per_object_env_step_for_step(task):
    assert play_both(task, copies=2, seed=100_000, episodes=1, greedy=0.9).terminated == 2  # both end served
    played = play_both(task, copies=1, seed=3, episodes=1, greedy=0.0)  # random stops: the time limit
    assert played.terminated == 0 and played.steps == shuttle_v0.TASKS[task].options["max_cycles"]


@pytest.mark.parametrize(
    "options",
    [
        {"grid_size": 3, "start_cells": None, "capacity": 2},  # crowded cells, fewer seats than listed slots
        {"reward_sharing": "individual", "state_future_requests": 3, "max_ride": 5},
        {"start_headings": ["east", "south", "west", "north"], "max_waiting_observed": 2, "service_reward_scale": 0.3},
        {"demand": "paper", "n_shuttles": 3, "start_cells": None, "grid_size": (5, 8), "max_cycles": 120},
        {"n_shuttles": 1, "start_cells": None, "poisson_rate": 0.0},  # one vehicle, four requests
        {"poisson_horizon": 400, "max_cycles": 60, "state_future_requests": 2},  # most requests never made
    ],
)
def test_variations_of_the_fleet_play_as_the_per_object_env_over_two_episodes(options):
    assert play_both("fleet_n4", copies=2, seed=11, episodes=2, greedy=0.8, **options).episodes == 4


def test_the_comparison_names_the_first_difference(monkeypatch):
    """A planted bug (the waiting charge of the reward halved) is caught at the first step it shows."""
    rewards = dynamics.rewards

    def halved(state, config):
        return rewards(state, config) * 0.5

    monkeypatch.setattr(dynamics, "rewards", halved)
    with pytest.raises(Mismatch) as caught:
        play_both("fleet_n2", copies=2, seed=0, episodes=1, greedy=0.5)
    assert str(caught.value) == "rewards differ in copy 0 at step 1"


# -- invariants -------------------------------------------------------------------------------------
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(1, 5),
    side=st.integers(2, 6),
    capacity=st.integers(1, 4),
    rate=st.floats(0.0, 2.0),
    greedy=st.floats(0.0, 1.0),
)
def test_no_seat_overfilled_no_passenger_lost_or_served_twice_clocks_run_on(seed, n, side, capacity, rate, greedy):
    options = {"n_shuttles": n, "grid_size": side, "start_cells": None, "capacity": capacity, "poisson_rate": rate}
    vec = shuttle_v0.vector_env(task="fleet_n4", num_envs=3, poisson_horizon=10, max_cycles=20, **options)
    observations, _ = vec.reset(seed=seed)
    state, rng = vec._state, np.random.default_rng(seed)
    for _ in range(45):  # two episodes or more of each copy
        before_t, before_served, before_released = state.t.copy(), state.served.copy(), state.released.copy()
        observations, _, _, _, infos = vec.step(choose(observations["action_mask"], rng, greedy))
        ended = np.isin(np.arange(3), infos["ended"])
        assert np.array_equal(state.t, np.where(ended, 0, before_t + 1))
        assert np.all((state.served >= before_served)[~ended]) and np.all((state.released >= before_released)[~ended])
        for episode in infos["episode"]:
            m = episode["metrics"]
            assert m["served"] + m["unserved"] == m["requests"] == m["released"] + m["unreleased"]
        for b in range(3):
            waiting = state.waiting[b, : state.n_waiting[b]]
            assert np.all(state.waiting[b, state.n_waiting[b] :] == -1) and np.all(np.diff(waiting) > 0)
            riding = state.seats[b][state.seats[b] >= 0]
            present = np.concatenate([waiting, riding])
            assert len(np.unique(present)) == len(present)  # nobody both waiting and riding, nor in two seats
            assert len(present) + state.served[b] == state.released[b]  # each made request waits, rides or was served
            assert np.all(present < state.released[b])
            made = state.request_time[b, : state.n_requests[b]] <= state.t[b]
            assert state.released[b] == made.sum()  # every request made by now, no other
            assert np.all(state.pickup_time[b, riding] >= state.request_time[b, riding])
            assert state.ride_steps[b] >= state.served[b] and state.wait_steps[b] >= 0  # a ride takes a step


def test_the_columns_of_served_passengers_are_never_read_again():
    """Overwriting a served request's columns with other cells and times (in range: an empty listing reads a
    placeholder column, masked) after each step changes nothing the face returns."""
    options = {"task": "fleet_n4", "num_envs": 4, "grid_size": 4, "start_cells": None}
    clean, scrambled = shuttle_v0.vector_env(**options), shuttle_v0.vector_env(**options)
    observations, _ = clean.reset(seed=7)
    scrambled.reset(seed=7)
    rng, scrambles = np.random.default_rng(7), 0
    for _ in range(120):
        state = scrambled._state
        for b in range(4):
            live = np.concatenate([state.waiting[b, : state.n_waiting[b]], state.seats[b][state.seats[b] >= 0]])
            served = np.setdiff1d(np.arange(state.released[b]), live)
            cells, times = rng.integers(0, 16, (2, len(served))), rng.integers(0, state.t[b] + 1, (2, len(served)))
            state.origin[b, served], state.destination[b, served] = cells
            state.request_time[b, served], state.pickup_time[b, served] = times
            scrambles += len(served)
        actions = choose(observations["action_mask"], rng, 0.9)
        observations, *clean_rest = clean.step(actions)
        theirs, *scrambled_rest = scrambled.step(actions)
        for name in observations:
            assert np.array_equal(observations[name], theirs[name])
        assert np.array_equal(clean_rest[0], scrambled_rest[0]) and np.array_equal(clean.state(), scrambled.state())
        assert [e["metrics"] for e in clean_rest[3]["episode"]] == [e["metrics"] for e in scrambled_rest[3]["episode"]]
    assert scrambles > 100


# -- the face --------------------------------------------------------------------------------------
def test_reset_seeds_copy_b_with_seed_plus_b():
    vec = shuttle_v0.vector_env(task="fleet_n4", num_envs=3)
    observations, infos = vec.reset(seed=40)
    assert infos == {}
    for b in range(3):
        env = shuttle_v0.parallel_env(task="fleet_n4")
        first, _ = env.reset(seed=40 + b)
        assert np.array_equal(observations["observation"][b], np.stack([first[a]["observation"] for a in env.agents]))
    assert vec.single_observation_space.contains({k: v[0, 0] for k, v in observations.items()})
    assert vec.state().shape == (3, *vec.state_space.shape)


def test_the_face_refuses_what_the_core_does_not_cover_in_one_line():
    with pytest.raises(ValueError) as caught:
        shuttle_v0.vector_env(task="fleet_n4", guidance="paper", reward="paper", duplicate_arrivals=True)
    assert str(caught.value) == (
        "the array fleet core does not cover guidance='paper' (it needs 'off'); reward='paper' (it needs "
        "'service'); duplicate_arrivals=True (the published env's quirk)"
    )
    with pytest.raises(ValueError, match=r"^the array fleet core does not cover demand='scenario' "):
        shuttle_v0.vector_env(
            task="fleet_n2", demand="scenario", scenario=[{"origin": (0, 0), "destination": (1, 1), "request_time": 0}]
        )
    with pytest.raises(ValueError, match=r"^env.n_shuttles must be an integer >= 1, got 0$"):
        shuttle_v0.vector_env(task="fleet_n4", n_shuttles=0, start_cells=None)
    with pytest.raises(ValueError) as caught:
        shuttle_v0.vector_env(task="fleet_n4", grid_size=41, start_cells=None)
    assert str(caught.value) == (
        "env.grid_size=(41, 41): the stop-action motion table of the grid would take about 2.11 GiB, "
        "more than masp's limit of 2 GiB (lower it)"
    )
    with pytest.raises(ValueError, match=r"^num_envs must be an integer >= 1, got 0$"):
        shuttle_v0.vector_env(task="fleet_n4", num_envs=0)
    with pytest.raises(ValueError) as caught:
        shuttle_v0.vector_env(task="fleet_n4", num_envs=10**6)
    assert str(caught.value).startswith(
        "num_envs=1000000, env.n_shuttles=4, requests per episode=4: the fleet core's arrays and one step's "
    )


def test_the_face_refuses_bad_actions_and_a_step_before_reset():
    vec = shuttle_v0.vector_env(task="fleet_n2", num_envs=2)
    with pytest.raises(RuntimeError, match="before reset"):
        vec.step(np.zeros((2, 2), int))
    vec.reset(seed=0)
    with pytest.raises(ValueError) as caught:
        vec.step(np.zeros((2, 3), int))
    assert str(caught.value) == "actions must be integers of shape (2, 2), got int64 of shape (2, 3)"
    with pytest.raises(ValueError) as caught:
        vec.step(np.full((2, 2), 12))
    assert str(caught.value) == "actions must be in [0, 12), got values from 12 to 12"
    with pytest.raises(ValueError, match=r"^actions must be integers"):
        vec.step(np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"^vector_env reset takes no options"):
        vec.reset(options={"scenario": []})


def test_rewards_are_the_team_service_charge_summed_as_python_sums():
    vec = shuttle_v0.vector_env(task="fleet_n4", num_envs=1)
    vec.reset(seed=0)
    state = vec._state
    state.seats[0, :, :] = -1
    state.seats[0, 0, :3] = [0, 1, 2]  # three riders on vehicle 0, one on vehicle 2
    state.seats[0, 2, 0] = 3
    state.n_waiting[0] = 2  # two waiting
    expected = ((0 + -0.1 * 3) + -0.1 * 0 + -0.1 * 1 + -0.1 * 0) + -0.1 * 2
    assert dynamics.rewards(state, vec.config).tolist() == [[expected] * 4]


def test_the_corrected_single_shuttle_task_with_stop_actions_plays_as_the_per_object_env():
    # The corrected task itself has turn actions, which the core does not play (it is refused, below).
    assert play_both("corrected", copies=2, seed=5, episodes=1, greedy=0.8, action_mode="stop").terminated == 2
    with pytest.raises(ValueError) as caught:
        shuttle_v0.vector_env(task="corrected")
    assert str(caught.value) == "the array fleet core does not cover action_mode='turn' (it needs 'stop')"
