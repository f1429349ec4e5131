"""Guards on the env rules that a plausible one-line slip would break unnoticed: the action mask at the grid's
edges (a mask that lets a shuttle try to drive off the grid), the steering of stop actions from the edges,
and a few rules whose exact values pin the clocks, the capacity and the reward.

The mask's contract (observation.action_mask): a heading action is marked exactly when taking it moves the
shuttle one cell; when none does, the marked heading actions only turn it in place. Each check plays the
action in a copy of the env and looks at where the shuttle went, so it does not restate the mask's code.
"""

import copy

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from masp.envs import shuttle_v0
from masp.envs.shuttle.config import HEADINGS, build_config
from masp.envs.shuttle.dynamics import move
from masp.envs.shuttle.steering import steer, steps_to_reach
from masp.envs.shuttle.types import Shuttle

A = "shuttle_0"
HEADING_ACTIONS = (0, 1, 2)  # forward, left, right
GRID = (5, 4)  # not square, so a slip between width and height shows


def edge_cells(width: int, height: int) -> list[tuple[int, int]]:
    return [(x, y) for x in range(width) for y in range(height) if x in (0, width - 1) or y in (0, height - 1)]


def moved_by_each_action(env) -> list[dict[int, bool]]:
    """Per shuttle: for each heading action (all shuttles taking it at once), whether it moved the shuttle."""
    before = [s.cell for s in env.world.shuttles]
    moved = [{} for _ in before]
    for action in HEADING_ACTIONS:
        trial = copy.deepcopy(env)
        trial.step(dict.fromkeys(trial.agents, action))
        for i, shuttle in enumerate(trial.world.shuttles):
            assert 0 <= shuttle.x < env.config.width and 0 <= shuttle.y < env.config.height
            moved[i][action] = shuttle.cell != before[i]
    return moved


def assert_mask_marks_the_moves(mask, moved: dict[int, bool], stay_action: bool, where) -> None:
    heading_marks = {a: bool(mask[a]) for a in HEADING_ACTIONS}
    if any(moved.values()):
        assert heading_marks == moved, where  # marked exactly when it moves: never toward the edge
    else:  # nothing moves: the marked heading actions are turns in place (or every action stays put)
        assert any(mask), where
    if stay_action:
        assert mask[3] == 1, where


@pytest.mark.parametrize("observation", ["paper", "full"])
@pytest.mark.parametrize("stay_action", [False, True])
@pytest.mark.parametrize("guidance", ["off", "paper"])
def test_on_every_edge_cell_and_heading_the_mask_marks_exactly_the_moves(guidance, stay_action, observation):
    width, height = GRID
    far = [{"origin": [2, 2], "destination": [2, 1], "request_time": 0}]  # so the guidance has a target
    for cell in edge_cells(width, height):
        for heading in HEADINGS:
            env = shuttle_v0.parallel_env(
                grid_size=GRID,
                start_cells=[cell],
                start_headings=[heading],
                demand="scenario",
                scenario=far,
                guidance=guidance,
                stay_action=stay_action,
                observation=observation,
                action_masks=True,
            )
            obs, _ = env.reset(seed=0)
            mask = obs[A]["action_mask"]
            np.testing.assert_array_equal(mask, env.action_masks()[A])
            where = (cell, heading)
            assert_mask_marks_the_moves(mask, moved_by_each_action(env)[0], stay_action, where)
            if guidance == "off":  # every neighbour on the grid is open: the mask is the grid's edge itself
                facing_out = {
                    "north": cell[1] == height - 1,
                    "east": cell[0] == width - 1,
                    "south": cell[1] == 0,
                    "west": cell[0] == 0,
                }[heading]
                assert mask[0] == (not facing_out), where


def test_the_gymnasium_view_gives_the_same_edge_masks():
    import gymnasium

    import masp.envs  # noqa: F401 - registers masp/Shuttle-v0

    width, height = GRID
    for cell in edge_cells(width, height):
        env = gymnasium.make(
            "masp/Shuttle-v0", grid_size=GRID, start_cells=[cell], start_headings=["east"], guidance="off"
        )
        _, info = env.reset(seed=0)
        assert info["action_mask"][0] == (cell[0] != width - 1), cell


@pytest.mark.parametrize("heading", range(4))
def test_steering_from_every_edge_cell_reaches_every_cell_on_the_grid(heading):
    """The stop actions' path follower, guidance off: from every edge cell and heading to every cell, within the
    open grid's estimate plus a U-turn, every move staying on the grid."""
    width, height = GRID
    config = build_config(grid_size=GRID, guidance="off", stay_action=True)
    cells = [(x, y) for x in range(width) for y in range(height)]
    for start in edge_cells(width, height):
        for target in cells:
            shuttle = Shuttle(0, *start, heading)
            budget = steps_to_reach(start, heading, target) + 2
            for _ in range(budget):
                if shuttle.cell == target:
                    break
                move(shuttle, steer(shuttle, target, config), width, height)
                assert 0 <= shuttle.x < width and 0 <= shuttle.y < height
            assert shuttle.cell == target, (start, heading, target)


def test_stop_actions_from_the_edges_drive_to_the_stop_they_name():
    width, height = GRID
    for cell in edge_cells(width, height):
        for heading in HEADINGS:
            origin = (width - 1 - cell[0], height - 1 - cell[1])  # the opposite side
            if origin == cell:
                continue
            env = shuttle_v0.parallel_env(
                grid_size=GRID,
                start_cells=[cell],
                start_headings=[heading],
                demand="scenario",
                scenario=[{"origin": list(origin), "destination": list(cell), "request_time": 0}],
                guidance="off",
                observation="full",
                action_mode="stop",
                stay_action=True,
                action_masks=True,
                max_onboard_observed=1,
                max_waiting_observed=1,
            )
            obs, _ = env.reset(seed=0)
            pickup = 3  # hold, home, one drop-off slot, then the pickup slot
            assert env.stop_targets(A)[pickup] == origin and obs[A]["action_mask"][pickup] == 1
            budget = steps_to_reach(cell, HEADINGS.index(heading), origin) + 2
            for _ in range(budget):
                env.step({A: pickup})
                if env.world.shuttles[0].cell == origin:
                    break
            assert env.world.shuttles[0].cell == origin, (cell, heading)


configs = st.fixed_dictionaries(
    {
        "n_shuttles": st.integers(1, 3),
        "grid_size": st.tuples(st.integers(2, 7), st.integers(2, 7)),
        "capacity": st.integers(1, 3),
        "demand": st.sampled_from(["paper", "poisson"]),
        "poisson_rate": st.floats(0.05, 1.0),
        "poisson_horizon": st.integers(0, 20),
        "observation": st.sampled_from(["paper", "full"]),
        "guidance": st.sampled_from(["paper", "off"]),
        "stay_action": st.booleans(),
        "faithful": st.booleans(),
        "max_cycles": st.integers(1, 40),
    }
)


@given(configs, st.integers(0, 2**16), st.integers(0, 2**16))
def test_no_masked_action_ever_tries_to_leave_the_grid(kwargs, seed, action_seed):
    """Random masked play from random starts: at every step each shuttle's mask marks exactly the heading
    actions that move it (so none that would drive off the grid), and a marked action moves it one cell."""
    rng = np.random.default_rng(action_seed)
    width, height = kwargs["grid_size"]
    n = kwargs["n_shuttles"]
    starts = [[int(rng.integers(width)), int(rng.integers(height))] for _ in range(n)]
    headings = [HEADINGS[int(rng.integers(4))] for _ in range(n)]
    env = shuttle_v0.parallel_env(**kwargs, start_cells=starts, start_headings=headings, action_masks=True)
    obs, _ = env.reset(seed=seed)
    while env.agents:
        moved = moved_by_each_action(env)
        actions = {}
        for i, agent in enumerate(env.agents):
            mask = obs[agent]["action_mask"]
            assert_mask_marks_the_moves(mask, moved[i], kwargs["stay_action"], (i, env.world.t))
            actions[agent] = int(rng.choice(np.flatnonzero(mask)))
        before = [s.cell for s in env.world.shuttles]
        obs, *_ = env.step(actions)
        for i, (agent, shuttle) in enumerate(zip(env.possible_agents, env.world.shuttles)):
            steps = abs(shuttle.x - before[i][0]) + abs(shuttle.y - before[i][1])
            assert steps == (1 if actions[agent] in HEADING_ACTIONS and moved[i][actions[agent]] else 0)


def short_ride(**kwargs):
    """Two shuttles, guidance off: A at (0, 0) facing north boards a request made at t = 0 at (0, 1) on step 1 and
    drops it off at (0, 3) on step 3, while B holds at (5, 5)."""
    return shuttle_v0.parallel_env(
        n_shuttles=2,
        grid_size=6,
        start_cells=[(0, 0), (5, 5)],
        guidance="off",
        stay_action=True,
        demand="scenario",
        scenario=[{"origin": [0, 1], "destination": [0, 3], "request_time": 0}],
        **kwargs,
    )


def drive_short_ride(env):
    env.reset(seed=0)
    for _ in range(3):
        result = env.step({A: 0, "shuttle_1": 3})
    return result


def test_an_episode_that_ends_on_its_last_allowed_step_is_terminated_not_truncated():
    _, _, terms, truncs, infos = drive_short_ride(short_ride(max_cycles=3))
    assert (terms[A], truncs[A]) == (True, False)  # everyone served: the time limit did not cut it
    assert infos[A]["episode"]["metrics"]["served"] == 1
    env = short_ride(max_cycles=2)  # one step short: cut by the limit with the passenger on board
    env.reset(seed=0)
    for _ in range(2):
        _, _, terms, truncs, _ = env.step({A: 0, "shuttle_1": 3})
    assert (terms[A], truncs[A]) == (False, True)


def test_mean_occupancy_is_per_shuttle_and_step():
    """A carries the passenger after steps 1 and 2 (dropped off at step 3), B nobody: 2 passenger-steps over
    3 steps of 2 shuttles."""
    _, _, _, _, infos = drive_short_ride(short_ride())
    metrics = infos[A]["episode"]["metrics"]
    assert metrics["mean_occupancy"] == pytest.approx(2 / 6)
    assert (metrics["episode_length"], metrics["mean_service"], metrics["distance"]) == (3, 3, 3)


def test_a_full_shuttle_is_guided_by_its_drop_offs_only():
    """Capacity 1: after boarding P1 (riding north to (5, 9)) the shuttle cannot board P2, waiting to the west,
    so the paper's guidance allows only the way to P1's destination."""
    scenario = [
        {"origin": [5, 6], "destination": [5, 9], "request_time": 0},
        {"origin": [2, 6], "destination": [2, 0], "request_time": 0},
    ]
    env = shuttle_v0.parallel_env(capacity=1, demand="scenario", scenario=scenario, action_masks=True)
    env.reset(seed=0)
    obs, *_ = env.step({A: 0})
    shuttle = env.world.shuttles[0]
    assert [p.index for p in shuttle.onboard] == [0] and shuttle.cell == (5, 6)
    assert shuttle.guidance.pickup_target is None and shuttle.guidance.dropoff_target.index == 0
    assert obs[A]["action_mask"].tolist() == [1, 0, 0]  # on to (5, 7); west toward P2 is not allowed
