"""The value-guided dispatcher: best-of-k cheapest insertion, each choice scored by its cost plus a learned
value of the state it leaves.

At every step, as ``reinsert_k`` (``masp.algos.planners.insertion.ReinsertionDispatcher``), the fleet's routes
are rebuilt from scratch: each vehicle's onboard drop-offs, then every waiting request in ``orders`` insertion
orders (oldest first, newest first, shuffled ones from a generator seeded by the clock). Each request goes to
the vehicle where its insertion adds least to

    completion time (the plan's drop-off times)  +  value(vehicle's route after)  -  value(its route before)

and of the ``orders`` fleet plans the one with the least total completion time plus the sum of its vehicles'
values is driven. The value (``model.ValueFunction``) prices what a plan leaves undone: where and when each
vehicle is free for the requests still to come. With the value at zero every score is the myopic one and the
dispatcher takes exactly ``reinsert_k``'s actions.

With ``exact_plan`` (one shuttle), the exact re-plan of the present requests (``replan.exact_replanner``,
``rolling_exact``'s solver) is one more candidate, the first: no plan finishes sooner, so with the value at zero
the dispatcher drives it at every step, as ``rolling_exact`` re-planning every step (its markov variant) does.

For training, ``epsilon`` > 0 explores: with that probability a decision drives a random one of the candidate
plans, among them one whose requests went to random vehicles with probability ``vehicle_noise``; and
``record`` collects each decision's candidates (``Decision``) for the trainer.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from masp.algos.planners import replan
from masp.algos.planners.heuristics import DROPOFF, Stop
from masp.algos.planners.insertion import RoutePolicy, added_cost, cheapest_insertion, oldest_first, shuttle_cost
from masp.algos.value.features import FeatureMaker
from masp.algos.value.model import ValueFunction, load_model
from masp.core import validation
from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.envs.shuttle.types import WAITING, Cell, EpisodeState, Passenger
from masp.networks.travel import MANHATTAN


@dataclass(frozen=True)
class Decision:
    """One decision's candidate plans, as the trainer replays them."""

    t: int
    remaining: np.ndarray  # (plans,) passenger-steps the plan still charges its passengers: sum of (ETA - t)
    rows: np.ndarray  # (plans, vehicles, features) each plan's post-decision features
    chosen: int  # the plan driven
    greedy: int  # the first ``greedy`` plans are the ones a greedy decision chooses among (no noisy one)


@dataclass
class _Plan:
    routes: list[list[Stop]]
    rows: np.ndarray
    values: np.ndarray


class ValueDispatcher(RoutePolicy):
    """Best-of-``orders`` reinsertion scored by cost plus ``value``; see the module."""

    every_step = True

    def __init__(
        self,
        value: ValueFunction,
        orders: int = 6,
        epsilon: float = 0.0,
        vehicle_noise: float = 0.0,
        seed: int = 0,
        name: str = "adp",
        exact_plan: bool = False,
    ) -> None:
        validation.integer("orders", orders, 1, 64)
        validation.number("epsilon", epsilon, 0.0, 1.0)
        validation.number("vehicle_noise", vehicle_noise, 0.0, 1.0)
        validation.seed("seed", seed)
        self.value, self.orders, self.epsilon, self.vehicle_noise = value, orders, epsilon, vehicle_noise
        self.seed, self.name = seed, name
        self.exact = replan.exact_replanner() if exact_plan else None
        self.record: list[Decision] | None = None

    @staticmethod
    def load(path: str | Path, weight: float = 1.0) -> ValueDispatcher:
        """The greedy dispatcher of a model file (``model.save_model``), with the orders and value weight it was
        trained and validated with; ``weight`` scales that value further (0: the myopic dispatcher)."""
        net, settings = load_model(path)
        value = ValueFunction.of(net, weight * settings.get("weight", 1.0))
        return ValueDispatcher(value, settings["orders"], exact_plan=settings.get("exact_plan", False))

    def reset(self, env: ShuttleParallelEnv, seed: int | None = None) -> None:
        if env.world.travel is not MANHATTAN:
            raise ValueError(f"{self.name} reads grid cells and plays on the grid only, not on {env.world.travel!r}")
        if self.exact is not None and env.config.n_shuttles != 1:
            raise ValueError(f"{self.name}: exact_plan re-plans one shuttle; this env has {env.config.n_shuttles}")
        super().reset(env, seed)
        self.features = FeatureMaker(env.config)
        self.rng = np.random.default_rng((self.seed, 0 if seed is None else seed))

    def targets(self) -> list[Cell | None]:
        self._reconcile()  # every step is a decision, also with nothing to do: the trainer sees each step
        self.plan([])
        return [route[0].cell if route else None for route in self.routes]

    def plan(self, new: list[Passenger]) -> None:
        world, capacity = self.env.world, self.env.config.capacity
        waiting = oldest_first([p for p in world.waiting if p.status == WAITING])
        start = self._drop_offs(world, capacity)
        plans = [self._insert(world, capacity, start, sequence) for sequence in self._sequences(world, waiting)]
        if self.exact is not None:
            plans.insert(0, self._scored(world, self.exact(world, capacity)))
        greedy = len(plans)
        exploring = self.epsilon > 0 and self.rng.random() < self.epsilon
        if exploring and self.vehicle_noise > 0 and waiting:
            plans.append(self._insert(world, capacity, start, waiting, noisy=True))
        remaining = np.array([self._remaining(world, capacity, plan.routes) for plan in plans], dtype=np.float64)
        scores = remaining + np.array([plan.values.sum() for plan in plans])
        chosen = int(self.rng.integers(len(plans))) if exploring else int(np.argmin(scores[:greedy]))
        if self.record is not None:
            self.record.append(Decision(world.t, remaining, np.stack([p.rows for p in plans]), chosen, greedy))
        self.routes = plans[chosen].routes

    def _sequences(self, world: EpisodeState, requests: list[Passenger]) -> list[list[Passenger]]:
        """The insertion orders of ``insertion_plan``: oldest first, newest first, then shuffled ones from a
        generator seeded by the clock (so that, the value at zero, the plans are ``reinsert_k``'s)."""
        if len(requests) <= 1:
            return [requests]
        rng = np.random.default_rng(world.t)
        shuffled = ([requests[i] for i in rng.permutation(len(requests))] for _ in range(self.orders - 2))
        return [requests, requests[::-1], *shuffled][: self.orders]

    def _drop_offs(self, world: EpisodeState, capacity: int) -> list[list[Stop]]:
        routes = []
        for s in world.shuttles:
            route: list[Stop] = []
            for p in s.onboard:
                route = cheapest_insertion(s, world.t, route, [Stop(p, DROPOFF)], capacity, world.travel)
            routes.append(route)
        return routes

    def _scored(self, world: EpisodeState, routes: list[list[Stop]]) -> _Plan:
        rows = self.features.rows(world, world.shuttles, routes)
        return _Plan(routes, rows, self.value(rows))

    def _insert(
        self,
        world: EpisodeState,
        capacity: int,
        start: list[list[Stop]],
        requests: list[Passenger],
        noisy: bool = False,
    ) -> _Plan:
        """Each request of ``requests``, in turn, into the vehicle where cost plus the change of value is
        least (``noisy``: into a random vehicle that fits it, with probability ``vehicle_noise``)."""
        shuttles = world.shuttles
        routes = list(start)
        plan = self._scored(world, routes)
        rows, values = plan.rows, plan.values
        for p in requests:
            trials, deltas = [], []
            for s, route in zip(shuttles, routes):
                base = shuttle_cost(world, s, route, capacity)
                fit = None if base is None else added_cost(world, s, route, base, p, capacity, None)
                if fit is not None:
                    deltas.append(fit[0])
                    trials.append((s.index, fit[1]))
            if not trials:
                continue
            indices = [i for i, _ in trials]
            trial_rows = self.features.rows(world, [shuttles[i] for i in indices], [r for _, r in trials])
            trial_values = self.value(trial_rows)
            scores = [d + v - values[i] for d, v, i in zip(deltas, trial_values, indices)]
            pick = int(np.argmin(scores))
            if noisy and self.rng.random() < self.vehicle_noise:
                pick = int(self.rng.integers(len(trials)))
            index = indices[pick]
            routes[index] = trials[pick][1]
            rows[index], values[index] = trial_rows[pick], trial_values[pick]
        return plan

    @staticmethod
    def _remaining(world: EpisodeState, capacity: int, routes: list[list[Stop]]) -> float:
        """Passenger-steps the plan still charges: each drop-off's ETA minus now, summed."""
        total = sum(shuttle_cost(world, s, route, capacity) for s, route in zip(world.shuttles, routes))
        drop_offs = sum(stop.kind == DROPOFF for route in routes for stop in route)
        return float(total - world.t * drop_offs)
