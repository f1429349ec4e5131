"""The look-ahead planners of masp/algos/planners/lookahead.py on hand-built states (docs/mutation.md): which futures
they plan (each scenario its own numbered draw, one plan for a known or an empty future), the moves they weigh
at the grid's edges, and the move each rule takes on futures worked out by hand."""

from __future__ import annotations

import pytest

from masp.algos.planners import lookahead
from masp.algos.planners.lookahead import LookaheadPolicy
from masp.algos.planners.replan import insertion_replanner
from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.demand import sample_future
from masp.envs.shuttle.dynamics import FORWARD_ACTION, LEFT_ACTION, RIGHT_ACTION, STAY_ACTION
from masp.envs.shuttle.types import WAITING, EpisodeState, Guidance, Passenger, Shuttle

NORTH, EAST, SOUTH, WEST = range(4)


class Stand:
    """The env as a planner reads it: its config, its world, its live agents and, in ``action_mode="stop"``,
    the cell each action drives to."""

    def __init__(self, world: EpisodeState, stops=None, agents=None, **options) -> None:
        self.config = build_config(n_shuttles=len(world.shuttles), **options)
        self.world = world
        self.possible_agents = [f"shuttle_{i}" for i in range(len(world.shuttles))]
        self.agents = list(self.possible_agents if agents is None else agents)
        self.stops = stops

    def stop_targets(self, agent: str) -> list:
        return list(self.stops[self.possible_agents.index(agent)])


def trip(p: Passenger) -> tuple:
    return (p.index, p.request_time, p.origin, p.destination)


class Recorder:
    """A re-planner that records what it is asked to plan (the clock, each shuttle's cell and heading, the
    capacity, the future's requests) and hands the call on to ``replan`` (default: nothing to do)."""

    def __init__(self, replan=None) -> None:
        self.replan = replan
        self.calls: list[tuple] = []

    def __call__(self, world: EpisodeState, capacity: int, future=()) -> list:
        shuttles = tuple((s.cell, s.heading) for s in world.shuttles)
        self.calls.append((world.t, shuttles, capacity, tuple(trip(p) for p in future)))
        if self.replan is None:
            return [[] for _ in world.shuttles]
        return self.replan(world, capacity, future)

    def futures(self) -> list[tuple]:
        return [call[3] for call in self.calls]


def world(*shuttles: Shuttle, t: int = 0, waiting=(), released: int | None = None) -> EpisodeState:
    waiting = list(waiting)
    for p in waiting:
        p.status = WAITING
    released = len(waiting) if released is None else released
    return EpisodeState(t=t, passengers=list(waiting), shuttles=list(shuttles), waiting=waiting, next_release=released)


def act(policy: LookaheadPolicy, env: Stand) -> dict:
    policy.reset(env)
    return policy.act({}, {})


# -- the futures planned ------------------------------------------------------------------------------------

POISSON = dict(grid_size=6, demand="poisson", poisson_rate=1.0, poisson_horizon=50, capacity=3, stay_action=True)


@pytest.mark.parametrize("rule", ["consensus", "expectation"])
def test_each_scenario_plans_its_own_numbered_draw_of_the_future(rule):
    """Scenario k is ``sample_future``'s draw k of the next ``horizon`` steps after the present (its requests
    numbered on from those released): K different futures, not one future K times."""
    env = Stand(world(Shuttle(0, 2, 2, NORTH), t=4, released=2), **POISSON)
    recorder = Recorder()
    act(LookaheadPolicy(recorder, "look", scenarios=3, horizon=5, rule=rule), env)
    drawn = [tuple(trip(p) for p in sample_future(env.config, 4, 2, 5, draw)) for draw in range(3)]
    assert len(set(drawn)) == 3 and all(drawn)
    assert all(p[0] >= 2 and 4 < p[1] <= 9 for future in drawn for p in future)
    moves = 1 if rule == "consensus" else 4  # expectation re-plans every scenario after each of the 4 moves
    assert recorder.futures() == drawn * moves
    assert {call[2] for call in recorder.calls} == {3}  # planned with the env's capacity


def test_the_default_is_eight_scenarios_of_ten_steps_by_consensus():
    env = Stand(world(Shuttle(0, 2, 2, NORTH), t=1, released=0), **POISSON)
    recorder = Recorder()
    policy = LookaheadPolicy(recorder, "look")
    assert (policy.name, policy.scenarios, policy.horizon, policy.rule) == ("look", 8, 10, "consensus")
    act(policy, env)
    assert recorder.futures() == [tuple(trip(p) for p in sample_future(env.config, 1, 0, 10, d)) for d in range(8)]
    assert [call[0] for call in recorder.calls] == [1] * 8  # consensus plans the present world


SCENARIO = [
    {"origin": [1, 1], "destination": [1, 3], "request_time": 0},
    {"origin": [4, 4], "destination": [4, 0], "request_time": 6},
]


def test_a_known_scenario_is_one_future_planned_once():
    first = Passenger(0, (1, 1), (1, 3), 0)
    env = Stand(world(Shuttle(0, 2, 2, NORTH), t=2, waiting=[first]), grid_size=5, demand="scenario", scenario=SCENARIO)
    recorder = Recorder()
    act(LookaheadPolicy(recorder, "look", scenarios=4, horizon=5), env)
    assert recorder.futures() == [((1, 6, (4, 4), (4, 0)),)]
    recorder.calls.clear()
    act(LookaheadPolicy(recorder, "look", scenarios=4, horizon=3), env)  # t = 6 is past the horizon
    assert recorder.futures() == [()]


def test_when_nothing_can_still_appear_the_present_is_planned_once():
    options = dict(grid_size=5, demand="poisson", poisson_rate=2.0, poisson_horizon=12)
    env = Stand(world(Shuttle(0, 2, 2, NORTH), t=12), **options)
    recorder = Recorder()
    act(LookaheadPolicy(recorder, "look", scenarios=3, horizon=4), env)
    assert recorder.futures() == [()]


def test_bad_options_are_refused_with_the_whole_message():
    with pytest.raises(ValueError, match=r"^scenarios must be an integer >= 1, got 0$"):
        LookaheadPolicy(Recorder(), "look", scenarios=0)
    with pytest.raises(ValueError, match=r"^horizon must be an integer >= 1, got 0$"):
        LookaheadPolicy(Recorder(), "look", horizon=0)
    with pytest.raises(ValueError, match=r"^rule must be one of 'consensus', 'expectation', got 'vote'$"):
        LookaheadPolicy(Recorder(), "look", rule="vote")
    one = LookaheadPolicy(Recorder(), "look", scenarios=1, horizon=1, rule="expectation")
    assert (one.scenarios, one.horizon, one.rule) == (1, 1, "expectation")


# -- the moves weighed ------------------------------------------------------------------------------------


def test_the_moves_weighed_stop_at_the_grid_edges_and_the_guidance():
    """Expectation plans the world one step on after each move of each shuttle, the others where they are:
    forward, left, right, stay, a move off the 6x3 grid or into a cell the guidance bars leaving the
    shuttle in its cell, turned."""
    guided = Shuttle(2, 3, 1, SOUTH, guidance=Guidance(rects=((3, 3, 0, 1),), unrestricted=False))
    shuttles = (Shuttle(0, 0, 0, WEST), Shuttle(1, 5, 2, EAST), guided)
    here = (((0, 0), WEST), ((5, 2), EAST), ((3, 1), SOUTH))
    options = dict(grid_size=(6, 3), demand="poisson", poisson_rate=0.0, stay_action=True, capacity=2)
    env = Stand(world(*shuttles, t=7), **options)
    recorder = Recorder()
    actions = act(LookaheadPolicy(recorder, "look", rule="expectation"), env)
    moved = {
        0: [((0, 0), WEST), ((0, 0), SOUTH), ((0, 1), NORTH), ((0, 0), WEST)],
        1: [((5, 2), EAST), ((5, 2), NORTH), ((5, 1), SOUTH), ((5, 2), EAST)],
        2: [((3, 0), SOUTH), ((3, 1), EAST), ((3, 1), WEST), ((3, 1), SOUTH)],
    }
    expected = [(8, here[:i] + (move,) + here[i + 1 :], 2, ()) for i in range(3) for move in moved[i]]
    assert recorder.calls == expected
    assert [(s.cell, s.heading) for s in env.world.shuttles] == list(here)  # the real world is not moved
    assert env.world.t == 7
    # nothing to do: every move costs nothing and the first action weighed is kept
    assert actions == {"shuttle_0": FORWARD_ACTION, "shuttle_1": FORWARD_ACTION, "shuttle_2": FORWARD_ACTION}


def test_without_a_stay_action_three_moves_are_weighed():
    env = Stand(world(Shuttle(0, 2, 2, NORTH)), grid_size=5, demand="poisson", poisson_rate=0.0, stay_action=False)
    recorder = Recorder()
    act(LookaheadPolicy(recorder, "look", rule="expectation"), env)
    assert [call[1] for call in recorder.calls] == [
        (((2, 3), NORTH),),
        (((1, 2), WEST),),
        (((3, 2), EAST),),
    ]


def test_stop_actions_are_weighed_by_the_cell_each_steers_to():
    """``action_mode="stop"``: each action the env does not mask names a cell; the move weighed is the
    steering step toward it, and the action returned is the stop's, not the heading's."""
    rider = Passenger(0, (4, 2), (4, 4), 0)
    stops = [[(2, 2), None, (2, 4), (4, 2), (0, 2)]]
    options = dict(grid_size=5, demand="poisson", poisson_rate=0.0, stay_action=True, observation="full")
    env = Stand(world(Shuttle(0, 2, 2, NORTH), waiting=[rider]), stops=stops, action_mode="stop", **options)
    recorder = Recorder(insertion_replanner())
    actions = act(LookaheadPolicy(recorder, "look", rule="expectation"), env)
    assert [call[1] for call in recorder.calls] == [
        (((2, 2), NORTH),),
        (((2, 3), NORTH),),
        (((3, 2), EAST),),
        (((1, 2), WEST),),
    ]
    assert actions == {"shuttle_0": 3}  # the stop at the rider, whose step is a right turn
    assert act(LookaheadPolicy(Recorder(insertion_replanner()), "look"), env) == {"shuttle_0": 3}


# -- the move each rule takes ----------------------------------------------------------------------------


def future_passengers(*trips) -> list[list[Passenger]]:
    return [[Passenger(10 + i, origin, destination, made)] for i, (origin, destination, made) in enumerate(trips)]


EAST_TRIP, WEST_TRIP = ((4, 2), (4, 3), 0), ((0, 2), (0, 1), 0)


def with_futures(monkeypatch, futures: list[list[Passenger]]) -> None:
    """Draw k is ``futures[k]``."""
    monkeypatch.setattr(lookahead, "sample_future", lambda config, t, released, horizon, draw: futures[draw])


def centre(rule: str, scenarios: int, **options) -> int:
    """One shuttle at the centre of a 5x5 grid facing north, planning with cheapest insertion."""
    env = Stand(world(Shuttle(0, 2, 2, NORTH)), grid_size=5, demand="poisson", poisson_rate=0.5, **options)
    return act(LookaheadPolicy(insertion_replanner(), "look", scenarios=scenarios, rule=rule), env)["shuttle_0"]


def test_the_rules_differ_on_futures_that_pull_apart(monkeypatch):
    """Two futures of a trip east, one of a trip west (each made at once). Each scenario's first leg from
    the moves, re-timed at t = 1: east (4, 2) is 1 step after right, 2 staying, 3 forward, 5 after left
    (a U-turn); west (0, 2) is 1 after left, 2 staying, 3 forward, 5 after right. Consensus: right has
    two scenarios' votes. Expectation: staying costs 3 * (2 + 1 + 1) = 12 in all, right 13."""
    with_futures(monkeypatch, future_passengers(EAST_TRIP, EAST_TRIP, WEST_TRIP))
    assert centre("consensus", 3, stay_action=True) == RIGHT_ACTION
    assert centre("expectation", 3, stay_action=True) == STAY_ACTION
    # without a stay action, forward (5 + 5 + 5) loses to right (3 + 3 + 7)
    assert centre("expectation", 3, stay_action=False) == RIGHT_ACTION


def test_one_scenario_each_way_ties_the_votes_and_the_total_decides(monkeypatch):
    """East (4, 2) -> (4, 3) and west (0, 3) -> (0, 4): right wins east alone (1 step), forward and left
    tie west (2). Among the three votes, right and forward total 1 + 4 and 3 + 2 steps, left 5 + 2; the
    tie between right and forward goes to the first weighed, forward."""
    with_futures(monkeypatch, future_passengers(EAST_TRIP, ((0, 3), (0, 4), 0)))
    assert centre("consensus", 2, stay_action=False) == FORWARD_ACTION


def test_a_shuttle_heads_where_a_sampled_request_will_appear(monkeypatch):
    """A request at (4, 2) made at t = 8 boards from t = 9 whatever the move: every scenario costs the
    same after each move, and the move that brings its pickup nearest (right, not left toward the
    drop-offs in the west) is taken."""
    with_futures(monkeypatch, future_passengers(((4, 2), (0, 2), 8), ((4, 2), (1, 2), 8)))
    assert centre("consensus", 2, stay_action=True) == RIGHT_ACTION


def test_a_request_that_boards_later_lets_staying_win_its_vote(monkeypatch):
    """Two scenarios of a request at (4, 2) made at t = 2, which boards from t = 3: right (there at t = 2)
    and staying (there at t = 3) both board it at 3 and share those votes; the third scenario's request
    west, made at once, makes staying (4) cheaper than right (7): stay, in the middle."""
    late_east = ((4, 2), (4, 3), 2)
    with_futures(monkeypatch, future_passengers(late_east, late_east, WEST_TRIP))
    assert centre("consensus", 3, stay_action=True) == STAY_ACTION


def test_a_request_straight_behind_is_met_by_turning_not_by_waiting():
    """A waiting request at (2, 0), straight behind a shuttle at (2, 2) facing north: staying leaves it
    a U-turn (2 + 2 steps) away, a left or right turn 3 steps: the shuttle turns (left, the first)."""
    rider = Passenger(0, (2, 0), (1, 0), 0)
    options = dict(grid_size=5, demand="poisson", poisson_rate=0.0, stay_action=True)
    env = Stand(world(Shuttle(0, 2, 2, NORTH), waiting=[rider]), **options)
    for rule in ("consensus", "expectation"):
        assert act(LookaheadPolicy(insertion_replanner(), "look", rule=rule), env) == {"shuttle_0": LEFT_ACTION}


def test_idle_shuttles_head_to_their_own_idle_cells():
    """Nothing to do, nothing to come: shuttle 0 at (0, 2) goes right toward its start (2, 2); shuttle 1
    at (4, 4) facing north turns left toward its start (0, 0); a finished agent gets no action."""
    shuttles = (Shuttle(0, 0, 2, NORTH), Shuttle(1, 4, 4, NORTH))
    options = dict(grid_size=5, demand="poisson", poisson_rate=0.0, stay_action=True, start_cells=[[2, 2], [0, 0]])
    env = Stand(world(*shuttles), **options)
    both = act(LookaheadPolicy(insertion_replanner(), "look"), env)
    assert both == {"shuttle_0": RIGHT_ACTION, "shuttle_1": LEFT_ACTION}
    env.agents = ["shuttle_1"]
    assert act(LookaheadPolicy(insertion_replanner(), "look"), env) == {"shuttle_1": LEFT_ACTION}


def test_each_shuttle_follows_its_own_route():
    """Two shuttles, one waiting request beside shuttle 1 (east of it): shuttle 1 goes for it, shuttle 0,
    with an empty route, heads home; by expectation too."""
    rider = Passenger(0, (4, 3), (4, 0), 0)
    shuttles = (Shuttle(0, 0, 2, NORTH), Shuttle(1, 3, 3, NORTH))
    options = dict(grid_size=5, demand="poisson", poisson_rate=0.0, stay_action=True, start_cells=[[2, 2], [3, 3]])
    env = Stand(world(*shuttles, waiting=[rider]), **options)
    for rule in ("consensus", "expectation"):
        assert act(LookaheadPolicy(insertion_replanner(), "look", rule=rule), env)["shuttle_1"] == RIGHT_ACTION
    assert act(LookaheadPolicy(insertion_replanner(), "look"), env)["shuttle_0"] == RIGHT_ACTION
