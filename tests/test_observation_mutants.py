"""masp/envs/shuttle/observation.py on one hand-built fleet state, every number worked out by hand
(docs/mutation.md): the "full" view in the grid and the heading frames, the centralized state with its
padding, the stop actions' targets, the paper view of a full shuttle, the action mask at the grid's edge and
under guidance (checked against move() everywhere on a small grid), and the spaces."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from masp.envs import shuttle_v0
from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.dynamics import FORWARD_ACTION, move
from masp.envs.shuttle.observation import (
    action_mask,
    full_observations,
    global_state,
    listed_waiting,
    nearest_drop_offs,
    observation_size,
    observation_space,
    paper_observation,
    state_size,
    state_space,
    stop_targets,
)
from masp.envs.shuttle.types import ONBOARD, SERVED, WAITING, EpisodeState, Guidance, Passenger, Shuttle

FLEET = dict(
    n_shuttles=2,
    grid_size=(5, 4),
    capacity=2,
    observation="full",
    max_waiting_observed=2,
    max_onboard_observed=2,
    other_onboard_observed=1,
    other_targets_observed=True,
    state_future_requests=2,
    max_cycles=20,
    start_cells=((0, 0), (4, 3)),
    action_mode="stop",
    stay_action=True,
)


def fleet_state() -> EpisodeState:
    """t = 4 on a 5 x 4 grid. Shuttle 0 at (1, 1) facing east carries A and B (full); shuttle 1 at (3, 2)
    facing north is empty and last drove to (0, 3). C, D, E wait; F and G are still to come."""
    a = Passenger(0, (0, 1), (4, 1), 0, status=ONBOARD, pickup_time=2, shuttle=0)
    b = Passenger(1, (1, 0), (1, 3), 1, status=ONBOARD, pickup_time=3, shuttle=0)
    c = Passenger(2, (0, 0), (2, 0), 1, status=WAITING)
    d = Passenger(3, (4, 3), (0, 3), 3, status=WAITING)
    e = Passenger(4, (2, 2), (2, 3), 4, status=WAITING)
    f = Passenger(5, (1, 0), (1, 2), 6)
    g = Passenger(6, (3, 3), (3, 0), 9)
    gone = Passenger(7, (0, 2), (0, 3), 0, status=SERVED)  # a ghost entry, no longer waiting
    shuttles = [Shuttle(0, 1, 1, heading=1, onboard=[a, b]), Shuttle(1, 3, 2, heading=0, target=(0, 3))]
    return EpisodeState(
        t=4, passengers=[a, b, c, d, e, f, g], shuttles=shuttles, waiting=[c, gone, d, e], next_release=5
    )


def test_the_sizes_count_every_block():
    config = build_config(**FLEET)
    assert observation_size(config) == 8 + 4 * 2 + 6 * 2 + (3 + 3 * 1 + 3 * 1) * 1
    assert state_size(config) == 1 + 7 * 2 + 6 * 2 + 4 * 2 * 2 + 6 * 2
    assert observation_size(build_config()) == 11


def test_the_spaces_bound_each_view():
    config = build_config(**FLEET)
    assert observation_space(config) == spaces.Box(-1.0, 1.0, (37,), np.float32)
    assert observation_space(build_config()) == spaces.Box(0.0, 1.0, (11,), np.float32)
    masked = observation_space(build_config(action_masks=True, stay_action=True))
    assert masked == spaces.Dict(
        {"observation": spaces.Box(0.0, 1.0, (11,), np.float32), "action_mask": spaces.Box(0, 1, (4,), np.int8)}
    )
    assert state_space(config) == spaces.Box(0.0, 1.0, (55,), np.float32)
    # gymnasium's Box equality ignores the dtype: the masks are int8, the views float32
    assert masked["action_mask"].dtype == np.int8 and masked["observation"].dtype == np.float32
    assert observation_space(config).dtype == np.float32 and state_space(config).dtype == np.float32


def test_the_waiting_listed_are_the_nearest_ties_to_the_longest_waiting():
    waiting, nearest = listed_waiting(fleet_state(), build_config(**FLEET))
    assert [p.index for p in waiting] == [2, 3, 4]  # C, D, E: the served ghost is not waiting
    assert nearest.tolist() == [[0, 2], [2, 1]]  # shuttle 0: C and E (both 2 away); shuttle 1: E (1), D (2)
    empty = EpisodeState(t=0, passengers=[], shuttles=fleet_state().shuttles)
    none_listed = listed_waiting(empty, build_config(**FLEET))[1]
    assert none_listed.shape == (2, 0) and none_listed.dtype == nearest.dtype  # integer indices even when empty


def test_ties_among_many_waiting_requests_go_to_the_longest_waiting():
    # 20 requests at (k % 4, 0), listed by request time, for a shuttle at (0, 0): distances 0, 1, 2, 3 repeat,
    # so the 8 nearest are the five at distance 0 and the first three at distance 1, each group oldest first
    waiting = [Passenger(k, (k % 4, 0), (4, 4), k, status=WAITING) for k in range(20)]
    state = EpisodeState(t=20, passengers=waiting, shuttles=[Shuttle(0, 0, 0, heading=0)], waiting=list(waiting))
    config = build_config(grid_size=(5, 5), observation="full", max_waiting_observed=8)
    assert listed_waiting(state, config)[1].tolist() == [[0, 4, 8, 12, 16, 1, 5, 9]]


def test_drop_offs_nearest_first():
    assert [p.index for p in nearest_drop_offs(fleet_state().shuttles[0])] == [1, 0]  # B 2 away, A 3
    # at (2, 2): A to (0, 2) and C to (2, 0) are 2 away, B to (3, 2) and D to (2, 3) 1 away; ties: boarded first
    onboard = [Passenger(k, (0, 0), cell, 0, status=ONBOARD) for k, cell in enumerate([(0, 2), (3, 2), (2, 0), (2, 3)])]
    assert [p.index for p in nearest_drop_offs(Shuttle(0, 2, 2, heading=0, onboard=onboard))] == [1, 3, 0, 2]


def test_the_full_view_in_grid_axes():
    obs = full_observations(fleet_state(), build_config(**FLEET))
    expected_0 = [
        *[0.2, 0.25, 0, 1, 0, 0, 1.0, 0.2],  # at (1, 1) of 5 x 4, facing east, full, t 4 of 20
        *[1, 0.6, 0, 0.1, 1, 0, 0.5, 0.05],  # A then B, in boarding order: offset to destination, ride time
        *[1, -0.2, -0.25, 0.4, 0, 0.15, 1, 0.2, 0.25, 0, 0.25, 0],  # C, E: offset, trip, wait
        *[0.4, 0.25, 0.0],  # shuttle 1: offset, load
        *[0, 0, 0],  # its next drop-off: none
        *[1, -0.2, 0.5],  # the stop it last drove to, (0, 3)
    ]
    expected_1 = [
        *[0.6, 0.5, 1, 0, 0, 0, 0.0, 0.2],
        *[0] * 8,
        *[1, -0.2, 0, 0, 0.25, 0, 1, 0.2, 0.25, -0.8, 0, 0.05],  # E, D
        *[-0.4, -0.25, 1.0],  # shuttle 0
        *[1, -0.4, 0.25],  # its nearest drop-off, B at (1, 3)
        *[0, 0, 0],  # no stop named yet
    ]
    assert obs.dtype == np.float32 and obs.shape == (2, 37)
    assert obs[0].tolist() == pytest.approx(expected_0)
    assert obs[1].tolist() == pytest.approx(expected_1)


def test_the_full_view_in_the_heading_frame():
    config = build_config(**{**FLEET, "n_shuttles": 1, "start_cells": ((0, 0),), "observation_frame": "heading"})
    state = fleet_state()
    state.shuttles = state.shuttles[:1]
    obs = full_observations(state, config)
    # facing east at (1, 1): free cells ahead 3, right (south) 1, behind 1, left (north) 2, over side - 1 = 4;
    # offsets are (ahead, right) over the longer side, 5: east is ahead, south is right
    assert obs[0].tolist() == pytest.approx(
        [
            *[0.75, 0.25, 0.25, 0.5, 0.2, 0.25, 1.0, 0.2],
            *[1, 0, -0.4, 0.05, 1, 0.6, 0, 0.1],  # B (nearer) then A
            *[1, -0.2, 0.2, 0.4, 0, 0.15, 1, 0.2, -0.2, 0, -0.2, 0],  # C, E
        ]
    )
    north = fleet_state().shuttles[1]  # at (3, 2) facing north: ahead 1, right 1, behind 2, left 3
    state.shuttles = [Shuttle(0, north.x, north.y, heading=0)]
    assert full_observations(state, config)[0, :4].tolist() == pytest.approx([0.25, 0.25, 0.5, 0.75])


def test_the_heading_frame_turns_each_shuttles_offsets_by_its_own_heading():
    config = build_config(**{**FLEET, "observation_frame": "heading"})
    state = fleet_state()
    rider = Passenger(8, (3, 0), (4, 2), 0, status=ONBOARD, pickup_time=2, shuttle=1)
    state.shuttles[1].onboard = [rider]  # at (3, 2) facing north: its destination, east, is to the right
    obs = full_observations(state, config)
    assert obs[1, 8:16].tolist() == pytest.approx([1, 0, 0.2, 0.1, 0, 0, 0, 0])  # (ahead 0, right 1) / 5
    assert obs[0, 8:12].tolist() == pytest.approx([1, 0, -0.4, 0.05])  # shuttle 0 faces east: B is to its left


def test_the_other_shuttles_come_in_turn_after_the_observer():
    # three shuttles at (0, 0), (2, 1), (4, 3) carrying 0, 1 and 2 of capacity 2: shuttle i lists i + 1, then i + 2
    config = build_config(
        n_shuttles=3,
        grid_size=(5, 4),
        capacity=2,
        observation="full",
        max_waiting_observed=1,
        max_onboard_observed=2,
        start_cells=((0, 0), (2, 1), (4, 3)),
    )
    riders = [Passenger(k, (0, 0), (1, 1), 0, status=ONBOARD, pickup_time=0) for k in range(3)]
    shuttles = [
        Shuttle(0, 0, 0, heading=0),
        Shuttle(1, 2, 1, heading=0, onboard=riders[:1]),
        Shuttle(2, 4, 3, heading=0, onboard=riders[1:]),
    ]
    obs = full_observations(EpisodeState(t=0, passengers=riders, shuttles=shuttles), config)
    assert obs.shape == (3, 28)
    assert obs[0, 22:].tolist() == pytest.approx([0.4, 0.25, 0.5, 0.8, 0.75, 1.0])  # shuttle 1, then 2
    assert obs[1, 22:].tolist() == pytest.approx([0.4, 0.5, 1.0, -0.4, -0.25, 0.0])  # shuttle 2, then 0
    assert obs[2, 22:].tolist() == pytest.approx([-0.8, -0.75, 0.0, -0.4, -0.5, 0.5])  # shuttle 0, then 1


def test_ride_and_wait_times_read_1_at_most_past_the_horizon():
    late = fleet_state()
    late.t = 30  # horizon 20: A rode 28 steps, B 27, C waited 29, E 26
    obs = full_observations(late, build_config(**FLEET))[0].tolist()
    assert [obs[11], obs[15]] == [1.0, 1.0]  # the onboard slots' ride times
    assert [obs[21], obs[27]] == [1.0, 1.0]  # the waiting slots' wait times


def test_requests_due_past_the_horizon_read_1_in_the_state():
    # the paper's schedule makes requests at t = 10, 20, 30, all after a 5-step episode has ended
    env = shuttle_v0.parallel_env(grid_size=(5, 5), max_cycles=5, state_future_requests=3)
    env.reset(seed=0)
    future = env.state()[-18:]
    assert future[0::6].tolist() == [1.0] * 3 and future[1::6].tolist() == [1.0] * 3  # present, steps until: 1


def test_the_paper_view_of_a_full_shuttle_names_no_pickup():
    config = build_config(grid_size=(5, 4), capacity=1)
    rider = Passenger(0, (1, 0), (1, 3), 0, status=ONBOARD, pickup_time=0)
    caller = Passenger(1, (3, 1), (0, 0), 1, status=WAITING)
    shuttle = Shuttle(0, 1, 1, heading=0, onboard=[rider])  # at (1, 1) facing north, full
    state = EpisodeState(t=2, passengers=[rider, caller], shuttles=[shuttle], waiting=[caller])
    # no pickup: its flag and distance are 0 and its cell is the shuttle's; the drop-off is 2 ahead (span 7)
    expected = [0.0, 1.0, 0.0, 2 / 7, 0.2, 0.25, 0.0, 0.2, 0.25, 0.2, 0.75]
    assert paper_observation(shuttle, state, config) == pytest.approx(expected)
    shuttle.onboard = []  # with room, the caller 2 cells east is the pickup
    assert paper_observation(shuttle, state, config)[2:9] == pytest.approx([2 / 7, 0.0, 0.2, 0.25, 0.0, 0.6, 0.25])


def test_the_centralized_state():
    expected = [
        0.2,
        *[0.2, 0.25, 0, 1, 0, 0, 1.0],
        *[0.6, 0.5, 1, 0, 0, 0, 0.0],
        *[1, 0, 0, 0.4, 0, 0.15, 1, 0.8, 0.75, 0, 0.75, 0.05],  # C, D: the oldest waiting first
        *[1, 0.8, 0.25, 0.1, 1, 0.2, 0.75, 0.05],  # shuttle 0's A and B
        *[0] * 8,  # shuttle 1 carries nobody
        *[1, 0.1, 0.2, 0, 0.2, 0.5, 1, 0.25, 0.6, 0.75, 0.6, 0.0],  # F, G: to come in 2 and 5 steps
    ]
    state = global_state(fleet_state(), build_config(**FLEET))
    assert state.dtype == np.float32 and state.tolist() == pytest.approx(expected)


def test_the_centralized_state_pads_what_is_missing_with_zeros():
    config = build_config(**{**FLEET, "max_waiting_observed": 4, "max_onboard_observed": 3, "state_future_requests": 3})
    state = global_state(fleet_state(), config).tolist()
    waiting = state[15:39]
    assert waiting[12:18] == pytest.approx([1, 0.4, 0.5, 0.4, 0.75, 0]) and waiting[18:] == [0] * 6  # E, then none
    onboard = state[39:63]
    assert onboard[8:12] == [0] * 4 and onboard[12:] == [0] * 12  # shuttle 0's third slot, shuttle 1's three
    future = state[63:]
    assert len(future) == 18 and future[12:] == [0] * 6
    late = fleet_state()
    late.t = 30  # past the horizon: the clock and every elapsed time read 1 at most
    clipped = global_state(late, build_config(**FLEET)).tolist()
    assert clipped[0] == 1.0 and clipped[20] == 1.0 and clipped[30] == 1.0


def test_stop_actions_drive_to_the_listed_stops():
    targets = stop_targets(fleet_state(), build_config(**FLEET))
    assert targets[0] == [(1, 1), (0, 0), (4, 1), (1, 3), None, None]  # full: no pickup
    assert targets[1] == [(3, 2), (4, 3), None, None, (2, 2), (4, 3)]  # hold, home, no drop-off, E, D


def test_the_mask_at_the_grids_edge():
    config = build_config(grid_size=(5, 4))
    top = Shuttle(0, 0, 3, heading=0)  # facing north on the top row, at the west edge
    top.guidance = Guidance()
    mask = action_mask(top, config)
    assert mask.tolist() == [0, 0, 1]  # only the right turn (east) moves
    assert observation_space(build_config(grid_size=(5, 4), action_masks=True))["action_mask"].contains(mask)  # int8
    assert action_mask(top, build_config(grid_size=(5, 4), stay_action=True)).tolist() == [0, 0, 1, 1]
    corner = Shuttle(0, 4, 0, heading=1)  # facing east at the south-east corner: forward off, left (north) on
    corner.guidance = Guidance()
    assert action_mask(corner, config).tolist() == [0, 1, 0]


def test_the_mask_under_guidance_that_blocks_every_move():
    config = build_config(grid_size=(5, 4))
    shuttle = Shuttle(0, 2, 1, heading=0)
    shuttle.guidance = Guidance((), unrestricted=False)
    assert action_mask(shuttle, config).tolist() == [1, 1, 1]  # nothing moves: every action stays
    assert action_mask(shuttle, build_config(grid_size=(5, 4), stay_action=True)).tolist() == [0, 0, 0, 1]
    shuttle.guidance = Guidance(((2, 2, 0, 0),), unrestricted=False)  # only the cell behind
    assert action_mask(shuttle, config).tolist() == [0, 1, 1]  # the first half of a U-turn
    edge = Shuttle(0, 2, 0, heading=2)  # facing south on the bottom row, behind allowed, ahead off the grid
    edge.guidance = Guidance(((2, 2, 1, 1),), unrestricted=False)
    assert action_mask(edge, config).tolist() == [0, 1, 1]


def test_the_mask_offers_the_u_turn_toward_the_west_edge():
    # on a 3 x 5 grid at (1, 3) facing east, only the cell behind, (0, 3), is allowed: the turns, then also stay
    shuttle = Shuttle(0, 1, 3, heading=1)
    shuttle.guidance = Guidance(((0, 0, 3, 3),), unrestricted=False)
    assert action_mask(shuttle, build_config(grid_size=(3, 5))).tolist() == [0, 1, 1]
    assert action_mask(shuttle, build_config(grid_size=(3, 5), stay_action=True)).tolist() == [0, 1, 1, 1]


@pytest.mark.parametrize("stay", [False, True])
def test_the_mask_marks_what_move_does_whatever_the_guidance(stay):
    """Every cell and heading of a 3 x 3 grid, under guidance allowing one cell, on the grid or just past its
    edge: the mask marks the heading actions that move; if none does, the turns when a move from the cell
    facing back would go, else every action (or stay alone)."""
    w, h = 3, 3
    config = build_config(grid_size=(w, h), stay_action=stay)
    for gx in range(-1, w + 1):
        for gy in range(-1, h + 1):
            guidance = Guidance(((gx, gx, gy, gy),), unrestricted=False)
            for x in range(w):
                for y in range(h):
                    for heading in range(4):
                        moves = []
                        for action in range(3):
                            probe = Shuttle(0, x, y, heading=heading, guidance=guidance)
                            move(probe, action, w, h)
                            moves.append(int(probe.cell != (x, y)))
                        back = Shuttle(0, x, y, heading=(heading + 2) % 4, guidance=guidance)
                        move(back, FORWARD_ACTION, w, h)
                        if any(moves):
                            expected = moves
                        elif back.cell != (x, y):
                            expected = [0, 1, 1]
                        else:
                            expected = [0, 0, 0] if stay else [1, 1, 1]
                        mask = action_mask(Shuttle(0, x, y, heading=heading, guidance=guidance), config)
                        assert mask.tolist() == expected + [1] * stay, (gx, gy, x, y, heading)
