"""The greedy heuristics, and the stops and steering every planner shares.

* ``NearestPolicy`` and ``WaitAwarePolicy``: the published greedy heuristics (docs/published-env.md,
  "Published heuristics"), re-scored every step. Because they act in the env, their event times follow
  the env's clock, which fixes the published scripts' one-step-early time stamps. With several
  shuttles, a waiting request is claimed by one shuttle only (best score first).
* ``Stop`` (a pickup or drop-off on a route) and ``PlannerBase`` (live agents, steering toward a cell per
  shuttle): what the route-based planners (``masp.algos.planners.insertion``) build on.

All planners read the env's world (perfect knowledge of the present, none of the future) and steer
with the env's heading-aware path follower (``masp.envs.shuttle.steering``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.envs.shuttle.steering import steer
from masp.envs.shuttle.types import SERVED, WAITING, Cell, Passenger, Shuttle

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


def manhattan(a: Cell, b: Cell) -> int:
    return abs(a[0] - b[0]) + abs(a[1] - b[1])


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
            if agent in env.agents:
                target = target if target is not None else idle_cell(env, shuttle)
                actions[agent] = (
                    stop_action(env.stop_targets(agent), target) if stops else steer(shuttle, target, env.config)
                )
        return actions


def stop_action(stops: list[Cell | None], target: Cell) -> int:
    """The stop action that drives to ``target``; when the observation does not list it (a waiting
    request beyond the nearest ones), the listed stop nearest to it."""
    listed = [(manhattan(cell, target), action) for action, cell in enumerate(stops) if cell is not None]
    return min(listed)[1]


def nearest_score(t: int, cell: Cell, stop: Stop) -> tuple:
    """Distance; ties to drop-offs, then to the passenger's generation order (the published rule)."""
    return (manhattan(cell, stop.cell), stop.kind != DROPOFF, stop.passenger.index)


def wait_aware_score(t: int, cell: Cell, stop: Stop) -> tuple:
    """Distance minus 0.5 x wait (pickups) or 0.25 x ride time (drop-offs), as published."""
    p, distance = stop.passenger, manhattan(cell, stop.cell)
    if stop.kind == PICKUP:
        score = distance - 0.5 * (t - p.request_time)
    else:
        score = distance - 0.25 * (t - p.pickup_time)
    return (score, distance, stop.kind != DROPOFF, p.index)


class GreedyPolicy(PlannerBase):
    """Every step, each shuttle heads for its best-scoring stop; a pickup is claimed once."""

    def __init__(self, score: Callable[[int, Cell, Stop], tuple], name: str) -> None:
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
            options += [(self.score(world.t, s.cell, stop), s.index, stop) for stop in stops]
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
