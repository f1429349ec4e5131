"""Look-ahead planners: plan on sampled futures of the demand, move where the expected cost is least.

Every myopic planner in masp routes the requests it has seen. A look-ahead planner also uses the demand
model it could sample from (Bent & Van Hentenryck 2004, online stochastic vehicle routing). At every
step it

1. draws ``scenarios`` futures of the next ``horizon`` steps from the env's own demand model
   (``demand.sample_future``: never the episode's real future);
2. plans each scenario, the present requests plus that future, with a re-planner of
   ``masp.algos.planners.replan`` (the exact solver for one shuttle, cheapest insertion for a fleet);
3. moves each shuttle by ``rule``: ``consensus`` takes the move most scenarios' plans make first (each
   plan re-timed from every candidate cell), ``expectation`` the move after which the re-planned
   scenarios cost least in total (one plan per scenario and move). Summing the re-timed costs instead
   (the regret approximation) stalls: between plans pulling opposite ways, staying costs each one step.

A shuttle with nothing to do heads where the sampled requests are likely to be served from (idle
repositioning), and a route can leave room for a request that is likely to appear. The futures are the
same numbered draws at every step (see ``sample_future``), so the action depends on the present state
only: the planner can label states a learner visited (DAgger).
"""

from __future__ import annotations

from dataclasses import replace

from masp.algos.planners.heuristics import Stop, idle_cell
from masp.algos.planners.insertion import route_cost
from masp.algos.planners.replan import Replanner
from masp.core import validation
from masp.envs.shuttle.demand import sample_future
from masp.envs.shuttle.dynamics import FORWARD_ACTION, LEFT_ACTION, RIGHT_ACTION, STAY_ACTION, target_cell
from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.envs.shuttle.steering import steer, steps_to_reach
from masp.envs.shuttle.types import Cell, EpisodeState, Shuttle
from masp.networks.travel import MANHATTAN

RULES = ("consensus", "expectation")


class LookaheadPolicy:
    """Acts on ``scenarios`` sampled futures of ``horizon`` steps by ``rule``; see the module."""

    def __init__(
        self, replan: Replanner, name: str, scenarios: int = 8, horizon: int = 10, rule: str = "consensus"
    ) -> None:
        validation.integer("scenarios", scenarios, 1)
        validation.integer("horizon", horizon, 1)
        validation.choice("rule", rule, RULES)
        self.replan = replan
        self.name = name
        self.scenarios = scenarios
        self.horizon = horizon
        self.rule = rule

    def reset(self, env: ShuttleParallelEnv, seed: int | None = None) -> None:
        if env.world.travel is not MANHATTAN:
            raise ValueError(
                f"{self.name} steers by the grid's headings and plays on the grid only, not on {env.world.travel!r}"
            )
        self.env = env

    def act(self, observations: dict, infos: dict) -> dict[str, int]:
        env, world = self.env, self.env.world
        config = env.config
        draws = 1 if config.demand == "scenario" else self.scenarios  # a known future needs one plan
        futures = [sample_future(config, world.t, world.next_release, self.horizon, draw) for draw in range(draws)]
        if not any(futures):  # nothing can still appear: one plan of the present
            futures = [[]]
        choose = self._consensus if self.rule == "consensus" else self._expectation
        return {
            agent: choose(agent, shuttle, futures)
            for agent, shuttle in zip(env.possible_agents, world.shuttles)
            if agent in env.agents
        }

    def _consensus(self, agent: str, shuttle: Shuttle, futures: list) -> int:
        """The move most scenarios' plans make first, their routes re-timed from each move's cell; ties
        go to the least total re-timed cost, then to the move that brings the routes' first stops (or
        the idle cell) nearest."""
        world, capacity, onboard = self.env.world, self.env.config.capacity, len(shuttle.onboard)
        routes = [self._plan(world, future)[shuttle.index] for future in futures]
        moves = self._moves(agent, shuttle)
        costs = [
            [route_cost(cell, world.t + 1, route, onboard, capacity, heading) for _, cell, heading in moves]
            for route in routes
        ]
        least = [min(row) for row in costs]
        votes = [sum(row[m] == low for row, low in zip(costs, least)) for m in range(len(moves))]
        goals = [route[0].cell if route else idle_cell(self.env, shuttle) for route in routes]
        keys = [
            (-votes[m], sum(row[m] for row in costs), sum(steps_to_reach(cell, heading, g) for g in goals))
            for m, (_, cell, heading) in enumerate(moves)
        ]
        return moves[keys.index(min(keys))][0]

    def _expectation(self, agent: str, shuttle: Shuttle, futures: list) -> int:
        """The move whose cost, every scenario re-planned from the world after it, is least in total."""
        world, capacity = self.env.world, self.env.config.capacity
        best = None
        for action, cell, heading in self._moves(agent, shuttle):
            after = _moved(world, shuttle.index, cell, heading)
            cost = 0
            for future in futures:
                plan = self._plan(after, future)
                cost += sum(
                    route_cost(s.cell, after.t, route, len(s.onboard), capacity, s.heading)
                    for s, route in zip(after.shuttles, plan)
                )
            if best is None or cost < best[0]:
                best = (cost, action)
        return best[1]

    def _plan(self, world: EpisodeState, future: list) -> list[list[Stop]]:
        return self.replan(world, self.env.config.capacity, future)

    def _moves(self, agent: str, shuttle: Shuttle) -> list[tuple[int, Cell, int]]:
        """(action, the cell it leads to, the heading there) for every action the shuttle can take."""
        config = self.env.config
        if config.action_mode == "stop":  # the env steers to the stop an action names
            stops = self.env.stop_targets(agent)  # None: masked
            options = [(a, steer(shuttle, cell, config)) for a, cell in enumerate(stops) if cell is not None]
        else:
            turns = (FORWARD_ACTION, LEFT_ACTION, RIGHT_ACTION) + ((STAY_ACTION,) if config.stay_action else ())
            options = [(a, a) for a in turns]
        moves = []
        for action, heading_action in options:
            if heading_action == STAY_ACTION:
                moves.append((action, shuttle.cell, shuttle.heading))
                continue
            heading, (x, y) = target_cell(shuttle, heading_action)
            on_grid = 0 <= x < config.width and 0 <= y < config.height and shuttle.guidance.allows(x, y)
            moves.append((action, (x, y) if on_grid else shuttle.cell, heading))
        return moves


def _moved(world: EpisodeState, index: int, cell: Cell, heading: int) -> EpisodeState:
    """The world one step on with shuttle ``index`` at ``cell`` (the others where they are), for planning:
    the step's boarding and drop-offs are left to the plan, which makes them at once."""
    shuttles = list(world.shuttles)
    shuttles[index] = replace(shuttles[index], x=cell[0], y=cell[1], heading=heading)
    return replace(world, t=world.t + 1, shuttles=shuttles)
