"""The greedy heuristics, and the stops and steering every planner shares.

* ``NearestPolicy`` and ``WaitAwarePolicy``: the published greedy heuristics (docs/published-env.md,
  "Published heuristics"), re-scored every step. Because they act in the env, their event times follow
  the env's clock, which fixes the published scripts' one-step-early time stamps. With several
  shuttles, a waiting request is claimed by one shuttle only (best score first).
* ``Stop`` (a pickup or drop-off on a route) and ``PlannerBase`` (live agents, steering toward a cell per
  shuttle): what the route-based planners (``masp.algos.planners.insertion``) build on.

All planners read the env's world (perfect knowledge of the present, none of the future), time their ways
by the world's ``travel`` (Manhattan distances on the grid, shortest travel times on a road network:
``masp.networks.travel``) and steer with the env's heading-aware path follower (``masp.envs.shuttle.steering``)
or, with stop actions, by the stop each action names.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.envs.shuttle.observation import HOME_STOP
from masp.envs.shuttle.steering import steer
from masp.envs.shuttle.types import SERVED, WAITING, Cell, Passenger, Shuttle
from masp.networks.travel import MANHATTAN, Travel

PICKUP, DROPOFF = "pickup", "dropoff"


@dataclass(frozen=True)
class Stop:
    passenger: Passenger
    kind: str  # PICKUP or DROPOFF

    @property
    def cell(self) -> Cell:
        return self.passenger.origin if self.kind == PICKUP else self.passenger.destination

    def done(self) -> bool:
        p = self.passenger
        if self.kind == PICKUP:
            return p.status != WAITING
        return p.status == SERVED


def idle_cell(env: ShuttleParallelEnv, shuttle: Shuttle) -> Cell:
    """Where a shuttle with nothing to do waits: its start cell (the centre in the paper)."""
    return env.config.shuttle_starts()[shuttle.index][0]


class PlannerBase:
    """Shared plumbing: live agents, the world, steering toward a cell per shuttle."""

    name = "planner"

    def reset(self, env: ShuttleParallelEnv, seed: int | None = None) -> None:
        self.env = env

    def targets(self) -> list[Cell | None]:
        raise NotImplementedError

    def act(self, observations: dict, infos: dict) -> dict[str, int]:
        env = self.env
        targets = self.targets()
        actions = {}
        stops = env.config.action_mode == "stop"
        for agent, shuttle, target in zip(env.possible_agents, env.world.shuttles, targets):
            if agent not in env.agents:
                continue
            if stops:  # nothing to do: the home stop, the shuttle's start (on any network)
                listed = env.stop_targets(agent)
                actions[agent] = stop_action(listed, listed[HOME_STOP] if target is None else target, env.world.travel)
            else:
                actions[agent] = steer(shuttle, idle_cell(env, shuttle) if target is None else target, env.config)
        return actions


def stop_action(stops: list[Cell | None], target: Cell, travel: Travel = MANHATTAN) -> int:
    """The stop action that drives to ``target``; when the observation does not list it (a waiting
    request beyond the nearest ones), the listed stop nearest to it."""
    listed = [(travel.time(cell, target), action) for action, cell in enumerate(stops) if cell is not None]
    return min(listed)[1]


def nearest_score(t: int, distance: int, stop: Stop) -> tuple:
    """Distance (the steps to the stop); ties to drop-offs, then to the passenger's generation order (the
    published rule)."""
    return (distance, stop.kind != DROPOFF, stop.passenger.index)


def wait_aware_score(t: int, distance: int, stop: Stop) -> tuple:
    """Distance minus 0.5 x wait (pickups) or 0.25 x ride time (drop-offs), as published."""
    p = stop.passenger
    if stop.kind == PICKUP:
        score = distance - 0.5 * (t - p.request_time)
    else:
        score = distance - 0.25 * (t - p.pickup_time)
    return (score, distance, stop.kind != DROPOFF, p.index)


class GreedyPolicy(PlannerBase):
    """Every step, each shuttle heads for its best-scoring stop; a pickup is claimed once."""

    def __init__(self, score: Callable[[int, int, Stop], tuple], name: str) -> None:
        self.score = score
        self.name = name

    def targets(self) -> list[Cell | None]:
        world, capacity = self.env.world, self.env.config.capacity
        waiting = [p for p in world.waiting if p.status == WAITING]
        options = []
        for s in world.shuttles:
            stops = [Stop(p, DROPOFF) for p in s.onboard]
            if len(s.onboard) < capacity:
                stops += [Stop(p, PICKUP) for p in waiting]
            options += [
                (self.score(world.t, s.steps_left + world.travel.time(s.cell, stop.cell), stop), s.index, stop)
                for stop in stops
            ]
        options.sort(key=lambda item: (item[0], item[1]))
        targets: list[Cell | None] = [None] * len(world.shuttles)
        claimed: set[int] = set()
        for _, i, stop in options:
            if targets[i] is not None or (stop.kind == PICKUP and id(stop.passenger) in claimed):
                continue
            targets[i] = stop.cell
            if stop.kind == PICKUP:
                claimed.add(id(stop.passenger))
        return targets


def NearestPolicy() -> GreedyPolicy:
    return GreedyPolicy(nearest_score, "nearest")


def WaitAwarePolicy() -> GreedyPolicy:
    return GreedyPolicy(wait_aware_score, "wait_aware")
