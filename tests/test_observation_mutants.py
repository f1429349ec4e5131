"""masp/envs/shuttle/observation.py on one hand-built fleet state, every number worked out by hand
(docs/mutation.md): the "full" view in the grid and the heading frames, the centralized state with its
padding, the stop actions' targets, the action mask at the grid's edge and under guidance, and the spaces."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.observation import (
    action_mask,
    full_observations,
    global_state,
    listed_waiting,
    nearest_drop_offs,
    observation_size,
    observation_space,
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


def test_the_waiting_listed_are_the_nearest_ties_to_the_longest_waiting():
    waiting, nearest = listed_waiting(fleet_state(), build_config(**FLEET))
    assert [p.index for p in waiting] == [2, 3, 4]  # C, D, E: the served ghost is not waiting
    assert nearest.tolist() == [[0, 2], [2, 1]]  # shuttle 0: C and E (both 2 away); shuttle 1: E (1), D (2)
    empty = EpisodeState(t=0, passengers=[], shuttles=fleet_state().shuttles)
    assert listed_waiting(empty, build_config(**FLEET))[1].shape == (2, 0)


def test_drop_offs_nearest_first():
    assert [p.index for p in nearest_drop_offs(fleet_state().shuttles[0])] == [1, 0]  # B 2 away, A 3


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
    assert action_mask(top, config).tolist() == [0, 0, 1]  # only the right turn (east) moves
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
