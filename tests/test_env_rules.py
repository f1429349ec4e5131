"""Rules of the world stated in the docs: multi-shuttle boarding, capacity, stay, guidance, time limits,
termination, abandonment, reward sharing, action masks, and clear errors for bad input."""

import json
from collections import deque

import numpy as np
import pytest

from masp.envs import shuttle_v0
from masp.envs.shuttle.types import spanning_rect

A, B = "shuttle_0", "shuttle_1"


def req(origin, destination, t=0, **extra):
    return {"origin": list(origin), "destination": list(destination), "request_time": t, **extra}


def fleet(**kwargs):
    base = dict(
        n_shuttles=2,
        grid_size=6,
        guidance="off",
        stay_action=True,
        demand="scenario",
        start_cells=[(0, 0), (2, 0)],
        start_headings=["east", "west"],
    )
    return shuttle_v0.parallel_env(**{**base, **kwargs})


def test_two_shuttles_reaching_an_origin_together_lowest_index_boards():
    env = fleet(scenario=[req((1, 0), (1, 5))])
    env.reset(seed=0)
    env.step({A: 0, B: 0})  # both drive into (1, 0)
    world = env.world
    assert [s.cell for s in world.shuttles] == [(1, 0), (1, 0)]
    assert [len(s.onboard) for s in world.shuttles] == [1, 0]
    assert world.passengers[0].shuttle == 0


def test_capacity_limits_boarding_and_a_second_shuttle_takes_the_rest():
    env = fleet(capacity=1, scenario=[req((1, 0), (1, 5)), req((1, 0), (3, 5))])
    env.reset(seed=0)
    env.step({A: 0, B: 0})
    assert [len(s.onboard) for s in env.world.shuttles] == [1, 1]


def test_stay_action_keeps_cell_and_heading():
    env = fleet(scenario=[req((4, 4), (5, 5))])
    env.reset(seed=0)
    env.step({A: 3, B: 3})
    assert [(s.cell, s.heading) for s in env.world.shuttles] == [((0, 0), 1), ((2, 0), 3)]


def test_heading_actions_turn_then_move_and_blocked_turns_still_rotate():
    env = shuttle_v0.parallel_env(
        guidance="off",
        demand="scenario",
        scenario=[req((9, 9), (0, 9))],
        start_cells=[(0, 0)],
        start_headings=["north"],
    )
    env.reset(seed=0)
    env.step({A: 1})  # left from north = west, off the grid: rotate in place
    s = env.world.shuttles[0]
    assert (s.cell, s.heading) == ((0, 0), 3)
    env.step({A: 2})  # right from west = north, move
    assert (s.cell, s.heading) == ((0, 1), 0)
    env.step({A: 2})  # east
    assert (s.cell, s.heading) == ((1, 1), 1)


def shortest_path_cells(a, b, width, height):
    """Union of all cells on shortest 4-neighbour paths from a to b, by BFS from both ends."""

    def bfs(src):
        dist = {src: 0}
        queue = deque([src])
        while queue:
            x, y = queue.popleft()
            for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
                if 0 <= nx < width and 0 <= ny < height and (nx, ny) not in dist:
                    dist[(nx, ny)] = dist[(x, y)] + 1
                    queue.append((nx, ny))
        return dist

    da, db = bfs(a), bfs(b)
    return {c for c in da if da[c] + db[c] == da[b]}


def test_rectangle_rule_equals_union_of_shortest_paths():
    rng = np.random.default_rng(0)
    for _ in range(200):
        w, h = rng.integers(2, 12, size=2)
        a = (int(rng.integers(w)), int(rng.integers(h)))
        b = (int(rng.integers(w)), int(rng.integers(h)))
        x0, x1, y0, y1 = spanning_rect(a, b)
        cells = {(x, y) for x in range(w) for y in range(h) if x0 <= x <= x1 and y0 <= y <= y1}
        assert cells == shortest_path_cells(a, b, w, h)


def test_guidance_only_allows_moves_toward_a_target_and_mask_says_which():
    env = shuttle_v0.parallel_env(demand="scenario", scenario=[req((5, 8), (0, 8))], action_masks=True)
    obs, _ = env.reset(seed=0)
    # at (5,5) facing north, the only target is due north: only "forward" moves
    assert obs[A]["action_mask"].tolist() == [1, 0, 0]
    obs, *_ = env.step({A: 1})  # left is blocked: the shuttle turns west in place
    s = env.world.shuttles[0]
    assert s.cell == (5, 5) and s.heading == 3
    assert obs[A]["action_mask"].tolist() == [0, 0, 1]  # right (to north) is the only move now


def test_mask_offers_the_u_turn_when_only_the_cell_behind_is_allowed():
    env = shuttle_v0.parallel_env(demand="scenario", scenario=[req((5, 2), (0, 2))], action_masks=True)
    obs, _ = env.reset(seed=0)
    assert obs[A]["action_mask"].tolist() == [0, 1, 1]


def test_fixed_env_truncates_at_the_time_limit_faithful_env_terminates():
    for faithful, expect in ((False, (False, True)), (True, (True, False))):
        env = shuttle_v0.parallel_env(faithful=faithful, max_cycles=3)
        env.reset(seed=0)
        for _ in range(3):
            _, _, terms, truncs, infos = env.step({A: 0})
        assert (terms[A], truncs[A]) == expect
        assert "episode" in infos[A] and env.agents == []


def test_fixed_env_waits_for_every_scheduled_request_faithful_does_not():
    scenario = [req((5, 6), (5, 7)), req((0, 0), (0, 1), t=10)]
    for faithful, expect_end in ((True, 2), (False, None)):
        env = shuttle_v0.parallel_env(faithful=faithful, guidance="off", demand="scenario", scenario=scenario)
        env.reset(seed=0)
        _, _, terms, *_ = env.step({A: 0})
        _, _, terms, *_ = env.step({A: 0})  # P1 delivered at t = 2, P2 not yet requested
        assert terms[A] == (expect_end == 2)


def guided_episode(env, seed):
    """Play one episode with the first action the guidance lets move (left when none does)."""
    env.reset(seed=seed)
    while env.agents:
        mask = env.action_masks()[A]
        _, _, terms, truncs, infos = env.step({A: next((a for a in (0, 1, 2) if mask[a]), 1)})
    return infos[A]["episode"]["metrics"], terms[A], truncs[A]


# Seeds whose guided faithful episode serves every request made so far before the next is due.
FAITHFUL_EARLY_ENDS = {13116: (29, 5), 17683: (19, 4), 35588: (18, 4)}  # seed: (end step, requests made)


@pytest.mark.parametrize("seed", FAITHFUL_EARLY_ENDS)
def test_faithful_episode_ending_before_its_last_request_counts_every_request(seed):
    metrics, terminated, _ = guided_episode(shuttle_v0.parallel_env(preset="paper", faithful=True), seed)
    end, made = FAITHFUL_EARLY_ENDS[seed]
    assert terminated and metrics["episode_length"] == end
    assert metrics["requests"] == 6 and metrics["released"] == made < 6
    assert metrics["unreleased"] == 6 - made and metrics["ended_early"] is True
    assert metrics["served"] == made and metrics["unserved"] == 6 - made


@pytest.mark.parametrize("faithful", [True, False])
def test_episodes_that_see_all_their_requests_did_not_end_early(faithful):
    for seed in range(5):
        metrics, terminated, _ = guided_episode(shuttle_v0.parallel_env(preset="paper", faithful=faithful), seed)
        assert terminated and metrics["ended_early"] is False
        assert metrics["requests"] == metrics["released"] == metrics["served"] == 6
        assert metrics["unreleased"] == metrics["unserved"] == 0


def test_a_time_limit_before_the_last_request_ends_the_episode_early():
    env = shuttle_v0.parallel_env(preset="paper", max_cycles=15)  # requests at 0, 0, 0, 10, 20, 30
    metrics, terminated, truncated = guided_episode(env, 0)
    assert truncated and not terminated
    assert (metrics["requests"], metrics["released"], metrics["unreleased"]) == (6, 4, 2)
    assert metrics["ended_early"] is True and metrics["unserved"] == 6 - metrics["served"]


def test_waiting_requests_leave_after_max_wait():
    env = shuttle_v0.parallel_env(
        demand="scenario", guidance="off", stay_action=True, scenario=[req((0, 0), (1, 1), max_wait=3)]
    )
    env.reset(seed=0)
    for _ in range(3):
        _, _, terms, _, infos = env.step({A: 3})
    assert terms[A]
    metrics = infos[A]["episode"]["metrics"]
    assert metrics["abandoned"] == 1 and metrics["served"] == 0
    assert metrics["requests"] == metrics["released"] == metrics["unserved"] == 1 and not metrics["ended_early"]


def test_team_reward_is_shared_and_individual_is_not():
    for sharing in ("individual", "team"):
        env = fleet(reward="paper", reward_sharing=sharing, scenario=[req((1, 0), (1, 5)), req((4, 4), (5, 5))])
        env.reset(seed=0)
        _, rewards, *_ = env.step({A: 0, B: 3})  # shuttle_0 boards P1
        if sharing == "team":
            assert rewards[A] == rewards[B] > 0
        else:
            assert rewards[A] > 0 and rewards[B] == 0


def test_service_reward_charges_each_passenger_step():
    env = fleet(
        reward="service",
        reward_sharing="team",
        service_reward_scale=1.0,
        scenario=[req((5, 5), (5, 4)), req((4, 4), (5, 5))],
    )
    env.reset(seed=0)
    _, rewards, *_ = env.step({A: 3, B: 3})
    assert rewards[A] == rewards[B] == -2.0


def test_individual_service_reward_charges_own_riders_and_a_share_of_the_waiting():
    # Three shuttles on row 0; A boards P1 at (1, 0), B boards P2 and P3 at (3, 0), C stays. P4 waits
    # throughout; at t = 2, A drops P1 at (1, 1) and P5 is made. Each shuttle pays 0.3 per own rider
    # and a third of 0.3 per waiting request, after the step's events.
    env = shuttle_v0.parallel_env(
        n_shuttles=3,
        grid_size=6,
        guidance="off",
        stay_action=True,
        reward="service",
        reward_sharing="individual",
        service_reward_scale=0.3,
        start_cells=[(0, 0), (2, 0), (5, 0)],
        start_headings=["east", "east", "north"],
        scenario=[
            req((1, 0), (1, 1)),
            req((3, 0), (3, 5)),
            req((3, 0), (4, 5)),
            req((5, 5), (4, 4)),
            req((0, 5), (0, 4), t=2),
        ],
    )
    C = "shuttle_2"
    env.reset(seed=0)
    _, rewards, *_ = env.step({A: 0, B: 0, C: 3})  # riders A 1, B 2, C 0; waiting: P4
    assert [len(s.onboard) for s in env.world.shuttles] == [1, 2, 0]
    assert [rewards[A], rewards[B], rewards[C]] == pytest.approx([-0.3 * (1 + 1 / 3), -0.3 * (2 + 1 / 3), -0.1])
    _, rewards, *_ = env.step({A: 1, B: 3, C: 3})  # A turns north and drops P1; waiting: P4, P5
    assert env.world.passengers[0].status == "served"
    assert [rewards[A], rewards[B], rewards[C]] == pytest.approx([-0.2, -0.3 * (2 + 2 / 3), -0.2])


HEADING_NAMES = ["north", "east", "south", "west"]


def _rotated(cell, size=8):  # a quarter turn clockwise: north becomes east
    return [cell[1], size - 1 - cell[0]]


def test_heading_frame_observation_is_the_same_in_a_rotated_world():
    """Turn the whole world (shuttles, requests, headings) a quarter: what each shuttle sees ahead
    and to its right does not change, only its absolute position (features 4-5) does."""
    requests = [req((1, 6), (5, 2)), req((6, 6), (0, 1)), req((3, 0), (7, 7), t=2)]
    cells, headings = [(1, 2), (5, 4)], [0, 3]
    actions = [{A: 0, B: 2}, {A: 2, B: 0}, {A: 0, B: 1}, {A: 1, B: 0}]

    def run(turns):
        rot = lambda c: c if turns == 0 else _rotated(c)  # noqa: E731
        env = shuttle_v0.parallel_env(
            n_shuttles=2,
            grid_size=8,
            guidance="off",
            demand="scenario",
            observation="full",
            observation_frame="heading",
            start_cells=[rot(c) for c in cells],
            start_headings=[HEADING_NAMES[(h + turns) % 4] for h in headings],
            scenario=[req(rot(r["origin"]), rot(r["destination"]), r["request_time"]) for r in requests],
        )
        obs, _ = env.reset(seed=0)
        seen = [obs]
        for step in actions:
            obs, *_ = env.step(step)
            seen.append(obs)
        return seen

    for plain, turned in zip(run(0), run(1)):
        for agent in (A, B):
            same = np.r_[0:4, 6 : len(plain[agent])]
            np.testing.assert_allclose(plain[agent][same], turned[agent][same], atol=1e-6)
    first = run(0)[0][A]
    assert first[:4].tolist() == pytest.approx([5 / 7, 6 / 7, 2 / 7, 1 / 7])  # free cells ahead, right, behind, left
    assert first[8 + 4 * 6 + 1 : 8 + 4 * 6 + 3].tolist() == pytest.approx(
        [4 / 8, 0.0]
    )  # nearest origin (1, 6): 4 ahead


def test_heading_frame_lists_onboard_passengers_nearest_destination_first():
    # Both board at (0, 1) on the first step; the one boarded first rides farther.
    env = shuttle_v0.parallel_env(
        guidance="off",
        demand="scenario",
        observation="full",
        observation_frame="heading",
        max_onboard_observed=1,
        start_cells=[(0, 0)],
        start_headings=["north"],
        scenario=[req((0, 1), (0, 9)), req((0, 1), (3, 1))],
    )
    env.reset(seed=0)
    obs, *_ = env.step({A: 0})
    assert [p.destination for p in env.world.shuttles[0].onboard] == [(0, 9), (3, 1)]
    onboard = obs[A][8:12]  # the one slot: present, ahead, right, ride time
    assert onboard[:3].tolist() == pytest.approx([1.0, 0.0, 3 / 10])  # (3, 1): 3 cells to the right


def test_other_shuttles_next_drop_offs_are_observed_when_asked():
    # B boards at (2, 1) and rides to (2, 5); A, at (0, 1) facing east, sees that stop 2 ahead, 4 left.
    env = fleet(
        observation="full",
        observation_frame="heading",
        other_onboard_observed=2,
        start_cells=[(0, 1), (2, 0)],
        start_headings=["east", "north"],
        scenario=[req((2, 1), (2, 5)), req((5, 5), (4, 4), t=9)],
    )
    env.reset(seed=0)
    obs, *_ = env.step({A: 3, B: 0})
    assert env.world.shuttles[1].onboard[0].destination == (2, 5)
    mine = obs[A]
    assert len(mine) == 8 + 4 * 6 + 6 * 8 + 3 + 3 * 2
    np.testing.assert_allclose(mine[-6:], [1.0, 2 / 6, -4 / 6, 0.0, 0.0, 0.0], atol=1e-6)
    assert not obs[B][-6:].any()  # A carries nobody


def stop_fleet(**kwargs):
    return fleet(
        observation="full",
        action_mode="stop",
        action_masks=True,
        max_onboard_observed=2,
        max_waiting_observed=2,
        **kwargs,
    )


def test_other_shuttles_last_stops_are_observed_when_asked():
    # A (0, 0) east sends itself to (3, 3), B (2, 0) west to (0, 2); both then stand at (1, 0).
    env = stop_fleet(
        other_targets_observed=True, observation_frame="heading", scenario=[req((3, 3), (5, 5)), req((0, 2), (4, 0))]
    )
    obs, _ = env.reset(seed=0)
    assert len(obs[A]["observation"]) == 8 + 4 * 2 + 6 * 2 + 3 + 3
    assert not obs[A]["observation"][-3:].any()  # nobody has been sent anywhere yet
    assert env.stop_targets(A)[5] == (3, 3) and env.stop_targets(B)[5] == (0, 2)
    obs, *_ = env.step({A: 5, B: 5})
    assert [s.cell for s in env.world.shuttles] == [(1, 0), (1, 0)]
    # A faces east: (0, 2) is 1 behind and 2 left. B faces west: (3, 3) is 2 behind and 3 right.
    np.testing.assert_allclose(obs[A]["observation"][-3:], [1.0, -1 / 6, -2 / 6], atol=1e-6)
    np.testing.assert_allclose(obs[B]["observation"][-3:], [1.0, -2 / 6, 3 / 6], atol=1e-6)
    obs, *_ = env.step({A: 0, B: 0})  # holding names the shuttle's own cell
    np.testing.assert_allclose(obs[A]["observation"][-3:], [1.0, 0.0, 0.0], atol=1e-6)


def test_state_lists_the_requests_still_to_come_when_asked():
    # 6x6 grid, horizon 500: requests at t = 0, 3 and 4; state() shows the next two still to come.
    plain = fleet(scenario=[req((1, 1), (2, 2)), req((3, 0), (0, 5), t=3), req((5, 5), (4, 4), t=4)])
    env = fleet(
        state_future_requests=2, scenario=[req((1, 1), (2, 2)), req((3, 0), (0, 5), t=3), req((5, 5), (4, 4), t=4)]
    )
    plain.reset(seed=0)
    env.reset(seed=0)
    assert env.state_space.shape[0] == plain.state_space.shape[0] + 2 * 6
    np.testing.assert_array_equal(env.state()[:-12], plain.state())
    np.testing.assert_allclose(
        env.state()[-12:],
        [
            1,
            3 / 500,
            3 / 6,
            0,
            0,
            5 / 6,  # present, in 3 steps, from, to
            1,
            4 / 500,
            5 / 6,
            5 / 6,
            4 / 6,
            4 / 6,
        ],
    )
    for _ in range(3):  # the second request is made at t = 3: the last one moves up, an empty slot follows
        env.step({A: 3, B: 3})
    np.testing.assert_allclose(env.state()[-12:], [1, 1 / 500, 5 / 6, 5 / 6, 4 / 6, 4 / 6, 0, 0, 0, 0, 0, 0])
    assert env.observation_space(A) == plain.observation_space(A)  # the shuttles never see the future


def test_stop_actions_drive_to_the_listed_stops_and_the_mask_marks_the_filled_slots():
    # A at (0, 0) sees two waiting requests; B, at (2, 0), too. Actions: hold, home, 2 drop-offs, 2 pickups.
    env = stop_fleet(capacity=1, scenario=[req((3, 3), (5, 5)), req((0, 2), (4, 0))])
    obs, _ = env.reset(seed=0)
    assert env.action_space(A).n == 6
    assert env.stop_targets(A) == [(0, 0), (0, 0), None, None, (0, 2), (3, 3)]  # nearest pickup first
    assert obs[A]["action_mask"].tolist() == [1, 1, 0, 0, 1, 1]
    for _ in range(2):
        obs, *_ = env.step({A: 4, B: 0})  # A drives to (0, 2) and boards; B holds
    assert env.world.shuttles[0].cell == (0, 2) and env.world.shuttles[1].cell == (2, 0)
    assert env.stop_targets(A) == [(0, 2), (0, 0), (4, 0), None, None, None]  # full: no pickups offered
    assert obs[A]["action_mask"].tolist() == [1, 1, 1, 0, 0, 0]
    obs, *_ = env.step({A: 5, B: 1})  # an empty slot holds
    assert env.world.shuttles[0].cell == (0, 2)


def test_stop_targets_are_the_cells_the_full_observation_lists():
    env = shuttle_v0.parallel_env(
        n_shuttles=3,
        grid_size=8,
        demand="poisson",
        poisson_rate=0.8,
        guidance="off",
        observation="full",
        stay_action=True,
        action_mode="stop",
        max_waiting_observed=3,
        max_onboard_observed=3,
        capacity=3,
    )
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(40):
        for i, agent in enumerate(env.agents):
            shuttle, o, targets = env.world.shuttles[i], obs[agent], env.stop_targets(agent)
            listed = []
            for slot in range(3):  # onboard slots: present, dx, dy, ride; then waiting: present, dx, dy, ...
                on, wait = o[8 + 4 * slot : 12 + 4 * slot], o[20 + 6 * slot : 26 + 6 * slot]
                listed.append(tuple(np.rint(on[1:3] * 8).astype(int) + shuttle.cell) if on[0] else None)
                full = len(shuttle.onboard) == 3
                listed.append(
                    tuple(np.rint(wait[1:3] * 8).astype(int) + shuttle.cell) if wait[0] and not full else None
                )
            assert targets[2:] == listed[0::2] + listed[1::2]
        obs, *_ = env.step({a: int(rng.integers(8)) for a in env.agents})


@pytest.mark.parametrize("expert", ["nearest", "dispatch", "reinsert"])
def test_planners_drive_the_same_episodes_with_stop_actions_as_with_turns(expert):
    from masp.algos.cloning.recording import make_expert

    kwargs = dict(
        n_shuttles=3,
        grid_size=8,
        demand="poisson",
        poisson_rate=0.5,
        poisson_horizon=40,
        guidance="off",
        observation="full",
        stay_action=True,
        max_waiting_observed=4,
        max_onboard_observed=4,
        start_cells=[(1, 1), (6, 1), (4, 6)],
    )
    for seed in range(3):
        episodes = []
        for mode in ("turn", "stop"):
            env, policy = shuttle_v0.parallel_env(action_mode=mode, **kwargs), make_expert(expert)
            obs, infos = env.reset(seed=seed)
            policy.reset(env, seed)
            cells = []
            while env.agents:
                obs, _, _, _, infos = env.step(policy.act(obs, infos))
                cells.append([s.cell for s in env.world.shuttles])
            episodes.append(cells)
        assert episodes[0] == episodes[1]


def test_paper_reset_observation_for_seed_0():
    obs, _ = shuttle_v0.parallel_env(faithful=True).reset(seed=0)
    np.testing.assert_allclose(obs[A], [1, 0, 4 / 18, 0, 0.5, 0.5, 0, 0.8, 0.6, 0.5, 0.5], atol=1e-6)


def test_poisson_demand_is_seeded_and_has_the_configured_rate():
    kwargs = dict(demand="poisson", poisson_rate=0.5, poisson_horizon=400, grid_size=15)
    env1, env2 = shuttle_v0.parallel_env(**kwargs), shuttle_v0.parallel_env(**kwargs)
    env1.reset(seed=7)
    env2.reset(seed=7)
    trips1 = [(p.origin, p.destination, p.request_time) for p in env1.world.passengers]
    trips2 = [(p.origin, p.destination, p.request_time) for p in env2.world.passengers]
    assert trips1 == trips2
    assert 150 < len(trips1) < 250  # 200 expected
    env2.reset(seed=8)
    assert trips1 != [(p.origin, p.destination, p.request_time) for p in env2.world.passengers]


def test_reset_options_scenario_overrides_demand_for_one_episode():
    env = shuttle_v0.parallel_env()
    env.reset(seed=0, options={"scenario": [req((1, 1), (2, 2), t=4)]})
    assert [(p.origin, p.request_time) for p in env.world.passengers] == [((1, 1), 4)]


# -- bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"colour": "red"}, "unknown shuttle env option"),
        ({"grid_size": 1}, "grid_size"),
        ({"grid_size": (4, 5, 6)}, "grid_size"),
        ({"n_shuttles": 0}, "n_shuttles"),
        ({"capacity": 0}, "capacity"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"observation": "pixels"}, "observation"),
        ({"reward": "money"}, "reward"),
        ({"guidance": "gps"}, "guidance"),
        ({"preset": "moon"}, "preset"),
        ({"faithful": "yes"}, "faithful"),
        ({"poisson_rate": -1.0}, "poisson_rate"),
        ({"n_shuttles": 2, "start_cells": [(1, 1)]}, "start_cells"),
        ({"start_cells": [(10, 1)]}, "outside"),
        ({"start_headings": ["up"]}, "heading"),
        ({"demand": "scenario"}, "scenario"),
        ({"render_mode": "vr"}, "render_mode"),
        ({"observation_frame": "polar"}, "observation_frame"),
        ({"other_onboard_observed": -1}, "other_onboard_observed"),
        ({"n_shuttles": 2, "other_onboard_observed": 1}, "observation='full'"),
        ({"observation_frame": "heading"}, "observation='full'"),
        ({"action_mode": "goto"}, "action_mode"),
        ({"other_targets_observed": True}, "action_mode='stop'"),
        ({"other_targets_observed": 1}, "True or False"),
        ({"state_future_requests": -1}, "state_future_requests"),
        ({"action_mode": "stop", "stay_action": True}, "observation='full'"),
        ({"action_mode": "stop", "observation": "full"}, "stay_action=True"),
    ],
)
def test_bad_config_values_name_the_problem(kwargs, message):
    with pytest.raises(ValueError, match=message):
        shuttle_v0.parallel_env(**kwargs)


@pytest.mark.parametrize(
    "actions, message",
    [
        ({A: 3}, r"must be in \[0, 3\)"),
        ({A: -1}, r"must be in \[0, 3\)"),
        ({A: 1.5}, "must be an integer"),
        ({A: 0, "shuttle_9": 0}, "unknown agent"),
        ({}, "missing action"),
        ([0], "must be a dict"),
    ],
)
def test_bad_actions_name_the_problem(actions, message):
    env = shuttle_v0.parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(actions)


def test_numpy_actions_are_accepted():
    env = shuttle_v0.parallel_env()
    env.reset(seed=0)
    env.step({A: np.int64(0)})
    env.step({A: np.array(1)})


def test_stepping_before_reset_or_after_the_end_is_an_error():
    env = shuttle_v0.parallel_env(max_cycles=1)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({A: 0})
    env.reset(seed=0)
    env.step({A: 0})
    with pytest.raises(RuntimeError, match="finished episode"):
        env.step({A: 0})


def test_unknown_agent_space_is_an_error():
    with pytest.raises(ValueError, match="unknown agent"):
        shuttle_v0.parallel_env().observation_space("bus_0")


@pytest.mark.parametrize(
    "content, message",
    [
        ("not json", "not valid JSON"),
        ('{"a": 1}', "must hold a list"),
        ('[{"origin": [0, 0], "destination": [1, 1]}]', "lacks request_time"),
        ('[{"origin": [0, 0], "destination": [0, 0], "request_time": 0}]', "origin == destination"),
        ('[{"origin": [0, 20], "destination": [1, 1], "request_time": 0}]', "outside"),
        ('[{"origin": [0, 1], "destination": [1, 1], "request_time": -2}]', "request_time"),
        ('[{"origin": "a", "destination": [1, 1], "request_time": 0}]', "pair of integers"),
        ('[{"origin": [0, 1], "destination": [1, 1], "request_time": 0, "vip": true}]', "unknown field"),
    ],
)
def test_malformed_scenario_files_name_the_problem(tmp_path, content, message):
    path = tmp_path / "scenario.json"
    path.write_text(content)
    with pytest.raises(ValueError, match=message):
        env = shuttle_v0.parallel_env(scenario=str(path))
        env.reset(seed=0)


def test_missing_scenario_file_is_named(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        shuttle_v0.parallel_env(scenario=tmp_path / "nope.json")


def test_scenario_file_round_trip(tmp_path):
    path = tmp_path / "scenario.json"
    path.write_text(json.dumps([req((1, 2), (3, 4), t=5), req((0, 0), (9, 9))]))
    env = shuttle_v0.parallel_env(scenario=path)
    env.reset(seed=0)
    assert [(p.name, p.origin, p.request_time) for p in env.world.passengers] == [("P1", (0, 0), 0), ("P2", (1, 2), 5)]
