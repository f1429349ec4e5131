"""Exact perfect-information solver for small single-vehicle dial-a-ride instances on a grid.

The vehicle moves one cell per time step (Manhattan metric), may wait anywhere for free, and picks up
or drops off in zero time. ``solve_exact`` knows every request in advance, so its optimum is a lower
bound on what any online policy can achieve on the same demand.

Algorithm: a label-setting dynamic programme. A state is (requests picked up, requests delivered, the
event node the vehicle stands at); a label on a state is a partial schedule summarised by
``(time, cost, ride deadlines of the passengers on board)``. Every extension adds one event, so the
states are processed layer by layer (``k`` events done) and a layer is complete before it is extended.

Least schedules. For a fixed visit sequence (and a fixed start label) the constraints - travel
times, releases, max_wait, max_ride - are difference constraints, whose feasible schedules are closed
under the componentwise minimum. The least one is integral and, as every objective here is
nondecreasing in the event times, optimal for that sequence; so only least schedules (least
completions of a label) need to be generated. In them a passenger without ``max_ride`` is picked up
as soon as the vehicle is there and released. With ``max_ride`` a *later* pickup may be needed (it
moves the ride deadline); then the pickup time is a longest path ending with the ride edge, and
telescoping that path (every max_ride is at least the distance driven on board) shows it starts at
the release of a request ``k`` picked up *later*, so the pickup happens by
``release_k - dist(origin_j, origin_k)``. The programme tries every integer pickup time up to that
cap, which is small: with no later releases there is nothing to wait for and no delay is tried.

Dominance. Label ``a`` dominates label ``b`` on the same state when ``a.time <= b.time``,
``a.cost <= b.cost`` and every on-board ride deadline of ``a`` is ``>=`` that of ``b``. Arriving
earlier is never worse because waiting is free: ``a`` can replay any completion of ``b`` at the same
times (same future pickups, so the same release / max_wait / max_ride checks; on-board passengers are
dropped at the same times, within ``a``'s later deadlines), and each objective's remaining cost
depends on those future times (or on the distance of the same sequence) alone. The least completion
of ``a`` along that sequence is then no worse and is among those generated, so by induction over the
layers a kept label always leads to an optimum. Without max_wait left in play, a *later* ``a`` also
dominates when it is cheaper by more than the delay can cost (see ``_dominates``).

Bounds. A beam search first finds a good schedule; a label whose lower bound (each remaining request
served on its own, right away) exceeds that schedule's value is not extended.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

from masp.networks.travel import MANHATTAN, Travel

from .requests import Cell, GridRequest

OBJECTIVES = ("service_time", "makespan", "distance", "wait")
MAX_REQUESTS = 10  # 3^n states: 10 requests take from a fraction of a second to ~20 s
BEAM_WIDTH = 50  # labels per layer in the bounding beam search: small, yet the bound is usually tight
DEFAULT_CAPACITY = 6  # the shuttle environment's default capacity
PICKUP, DROPOFF = "pickup", "dropoff"
_UNBOUNDED = float("inf")


class InfeasibleError(ValueError):
    """No single-vehicle schedule satisfies the max_wait / max_ride constraints."""


@dataclass(frozen=True)
class ExactSolution:
    """An optimal schedule. Times are absolute; the caller subtracts its own request times.

    ``value`` is the optimised objective: the sum of (drop-off - release) for ``service_time``, the
    end time for ``makespan``, the driven distance for ``distance`` and the sum of (pickup - release)
    for ``wait``.
    """

    objective: str
    value: int
    pickup_times: tuple[int, ...]
    dropoff_times: tuple[int, ...]
    sequence: list[tuple[int, str]]
    distance: int
    end_time: int  # last drop-off, or the return to the start when asked for
    release_times: tuple[int, ...]

    def waits(self, request_times: Sequence[int] | None = None) -> list[int]:
        """Pickup - request time per request; the request times default to the release times."""
        origins = self.release_times if request_times is None else tuple(request_times)
        if len(origins) != len(self.pickup_times):
            raise ValueError(f"expected {len(self.pickup_times)} request times, got {len(origins)}")
        return [pickup - t for pickup, t in zip(self.pickup_times, origins)]

    def in_vehicle_times(self) -> list[int]:
        return [drop - pickup for pickup, drop in zip(self.pickup_times, self.dropoff_times)]

    def mean_wait(self, request_times: Sequence[int] | None = None) -> float:
        """Mean W."""
        return _mean(self.waits(request_times))

    def mean_in_vehicle(self) -> float:
        """Mean IV."""
        return _mean(self.in_vehicle_times())

    def mean_service(self, request_times: Sequence[int] | None = None) -> float:
        """Mean W + IV, i.e. mean drop-off - request time."""
        return self.mean_wait(request_times) + self.mean_in_vehicle()


def _mean(values: list[int]) -> float:
    return sum(values) / len(values) if values else 0.0


class _Label(NamedTuple):
    time: int  # time of the last event
    cost: int  # objective-specific accumulated cost (see _Search)
    deadlines: tuple  # latest drop-off per request (inf when not on board or unbounded); () if no max_ride
    distance: int
    parent: _Label | None
    event: tuple[int, str] | None


def solve_exact(
    requests: Sequence[GridRequest],
    start: Cell,
    capacity: int = DEFAULT_CAPACITY,
    objective: str = "service_time",
    return_to_start: bool = False,
    start_time: int = 0,
    travel: Travel = MANHATTAN,
) -> ExactSolution:
    """Optimal single-vehicle schedule serving every request (see the module docstring), the legs timed by
    ``travel`` (the grid's Manhattan distances; a road network's travel times, its node ids the places).

    Raises ``ValueError`` for bad input and ``InfeasibleError`` when the time constraints cannot all
    be met. Ties are broken by the end time (``makespan`` keeps the first optimum found).
    """
    _validate(requests, start, capacity, objective, start_time, travel)
    start = tuple(start) if travel is MANHATTAN else start
    search = _Search(list(requests), start, capacity, objective, return_to_start, start_time, travel)
    search.check_each_request()
    return search.solve()


def _validate(requests, start, capacity, objective, start_time, travel) -> None:
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; expected one of {OBJECTIVES}")
    if not isinstance(capacity, int) or capacity < 1:
        raise ValueError(f"capacity must be an integer >= 1, got {capacity!r}")
    if start_time < 0:
        raise ValueError(f"start_time must be >= 0, got {start_time}")
    if travel is MANHATTAN and len(start) != 2:
        raise ValueError(f"start must be an (x, y) cell, got {start!r}")
    if len(requests) > MAX_REQUESTS:
        raise ValueError(
            f"solve_exact handles at most {MAX_REQUESTS} requests (the state space grows like 3^n), got {len(requests)}"
        )
    for i, request in enumerate(requests):
        if not isinstance(request, GridRequest):
            raise TypeError(f"request {i} is not a GridRequest: {request!r}")
        for name in ("release_time", "max_wait", "max_ride"):
            value = getattr(request, name)
            if value is not None and value < 0:
                raise ValueError(f"request {i}: {name} must be >= 0, got {value}")


class _Search:
    """One instance: the node distances, the per-objective cost rules and the labelling loop.

    Nodes: 0 is the start, ``1 + i`` the origin of request ``i``, ``1 + n + i`` its destination.
    """

    def __init__(self, requests, start, capacity, objective, return_to_start, start_time, travel):
        self.requests = requests
        self.n = len(requests)
        self.capacity = capacity
        self.objective = objective
        self.return_to_start = return_to_start
        self.start_time = start_time
        cells = [start] + [r.origin for r in requests] + [r.destination for r in requests]
        self.dist = [[travel.time(a, b) for b in cells] for a in cells]
        self.release = [r.release_time for r in requests]
        self.latest_pickup = [_UNBOUNDED if r.max_wait is None else r.release_time + r.max_wait for r in requests]
        self.max_ride = [r.max_ride for r in requests]
        self.track_deadlines = any(ride is not None for ride in self.max_ride)
        self.wait_limited = sum(1 << j for j, r in enumerate(requests) if r.max_wait is not None)
        # The label cost: the wait sum, the service-time sum, the distance, or nothing for makespan
        # (its value is the label time itself).
        self.cost_on_pickup = objective == "wait"
        self.cost_on_dropoff = objective == "service_time"
        self.cost_is_distance = objective == "distance"

    def check_each_request(self) -> None:
        """Reject constraints that fail for a request on its own, naming the request."""
        for i, request in enumerate(self.requests):
            trip = self.dist[1 + i][1 + self.n + i]
            if request.max_ride is not None and request.max_ride < trip:
                raise InfeasibleError(
                    f"request {i}: max_ride {request.max_ride} is shorter than its trip distance {trip}"
                )
            earliest = max(self.release[i], self.start_time + self.dist[0][1 + i])
            if earliest > self.latest_pickup[i]:
                raise InfeasibleError(
                    f"request {i}: the vehicle reaches its origin at {earliest} at the earliest, "
                    f"after release + max_wait = {self.latest_pickup[i]}"
                )

    def solve(self) -> ExactSolution:
        root = self._root()
        bound = self._beam_value(root)
        layer = {(0, 0, 0): [root]}
        for _ in range(2 * self.n):
            layer = self._extend(layer, bound)
            if not layer:
                raise InfeasibleError("no single-vehicle schedule meets all max_wait / max_ride constraints together")
        return self._best(layer)

    def _root(self) -> _Label:
        deadlines = (_UNBOUNDED,) * self.n if self.track_deadlines else ()
        return _Label(self.start_time, 0, deadlines, 0, None, None)

    def _children(self, state: tuple[int, int, int], label: _Label):
        """Yield (state, label) for every feasible next event."""
        picked, delivered, node = state
        onboard = picked & ~delivered
        for j in range(self.n):
            bit = 1 << j
            if not picked & bit:
                if onboard.bit_count() < self.capacity:
                    for child in self._pickups(label, node, j, picked | bit):
                        yield (picked | bit, delivered, 1 + j), child
            elif onboard & bit:
                child = self._dropoff(label, node, j)
                if child is not None:
                    yield (picked, delivered | bit, 1 + self.n + j), child

    def _beam_value(self, root: _Label) -> float:
        """Value of the best schedule a beam search finds (inf if none): the bound to prune with.

        Each layer keeps only the ``BEAM_WIDTH`` labels with the smallest lower bound.
        """
        layer = {(0, 0, 0): [root]}
        for _ in range(2 * self.n):
            children = self._extend(layer, _UNBOUNDED)
            labels = ((state, label) for state, front in children.items() for label in front)
            layer = {}
            for state, label in heapq.nsmallest(BEAM_WIDTH, labels, key=lambda item: self._lower_bound(*item)):
                layer.setdefault(state, []).append(label)
        return min(
            (self._final_key(node, label)[0] for (_, _, node), front in layer.items() for label in front),
            default=_UNBOUNDED,
        )

    def _extend(self, layer: dict, bound: float) -> dict:
        successors: dict = {}
        for state, front in layer.items():
            for label in front:
                # Strictly worse than a known schedule: cannot be optimal, not even on a tie.
                if self._lower_bound(state, label) > bound:
                    continue
                for child_state, child in self._children(state, label):
                    _insert(successors.setdefault(child_state, []), child, self._delay_slope(child_state))
        return successors

    def _lower_bound(self, state: tuple[int, int, int], label: _Label) -> int:
        """A value no completion of ``label`` beats: each remaining request served alone, right away."""
        picked, delivered, node = state
        dist, n, t = self.dist, self.n, label.time
        home = self._home_leg(node)
        costs, ends, reaches = [0], [t + home], [home]
        for j in range(n):
            bit = 1 << j
            if delivered & bit:
                continue
            dest = 1 + n + j
            if picked & bit:
                reach = dist[node][dest]
                dropoff = t + reach
            else:
                pickup = max(t + dist[node][1 + j], self.release[j])
                dropoff = pickup + dist[1 + j][dest]
                reach = dist[node][1 + j] + dist[1 + j][dest]
                if self.cost_on_pickup:
                    costs.append(pickup - self.release[j])
            if self.cost_on_dropoff:
                costs.append(dropoff - self.release[j])
            ends.append(dropoff + self._home_leg(dest))
            reaches.append(reach + self._home_leg(dest))
        if self.objective == "makespan":
            return max(ends)
        if self.objective == "distance":
            return label.distance + max(reaches)
        return label.cost + sum(costs)

    def _delay_slope(self, state: tuple[int, int, int]) -> int | None:
        """Bound on how much a completion's cost grows per step it is postponed as a whole.

        ``None`` when postponing may break a max_wait or changes the value itself (makespan).
        """
        picked, delivered, _ = state
        if self.objective == "makespan" or self.wait_limited & ~picked:
            return None
        if self.objective == "service_time":
            return self.n - delivered.bit_count()
        if self.objective == "wait":
            return self.n - picked.bit_count()
        return 0

    def _home_leg(self, node: int) -> int:
        return self.dist[node][0] if self.return_to_start else 0

    def _pickups(self, label: _Label, node: int, j: int, picked: int) -> list[_Label]:
        """Pickups of ``j`` (``picked`` includes it): at once, or also later if ``j`` is ride-limited."""
        leg = self.dist[node][1 + j]
        earliest = max(label.time + leg, self.release[j])
        if earliest > self.latest_pickup[j]:
            return []
        ride = self.max_ride[j]
        if ride is None:
            times = [earliest]
        else:
            latest = min(self.latest_pickup[j], self._latest_useful_pickup(j, picked))
            times = range(earliest, max(earliest, latest) + 1)
        children = []
        for time in times:
            cost = label.cost + (time - self.release[j] if self.cost_on_pickup else 0)
            cost += leg if self.cost_is_distance else 0
            deadlines = label.deadlines
            if ride is not None:
                deadlines = deadlines[:j] + (time + ride,) + deadlines[j + 1 :]
            children.append(_Label(time, cost, deadlines, label.distance + leg, label, (j, PICKUP)))
        return children

    def _latest_useful_pickup(self, j: int, picked: int) -> float:
        """Latest pickup of ``j`` a least completion can use: a later release minus the way there."""
        caps = [self.release[k] - self.dist[1 + j][1 + k] for k in range(self.n) if not picked & (1 << k)]
        return max(caps, default=-1)

    def _dropoff(self, label: _Label, node: int, j: int) -> _Label | None:
        leg = self.dist[node][1 + self.n + j]
        time = label.time + leg
        deadlines = label.deadlines
        if self.max_ride[j] is not None:
            if time > deadlines[j]:
                return None
            deadlines = deadlines[:j] + (_UNBOUNDED,) + deadlines[j + 1 :]
        cost = label.cost + (time - self.release[j] if self.cost_on_dropoff else 0)
        cost += leg if self.cost_is_distance else 0
        return _Label(time, cost, deadlines, label.distance + leg, label, (j, DROPOFF))

    def _best(self, layer: dict) -> ExactSolution:
        candidates = (
            (self._final_key(node, label), label, node) for (_, _, node), front in layer.items() for label in front
        )
        (value, _), label, node = min(candidates, key=lambda candidate: candidate[0])
        home = self._home_leg(node)
        return self._solution(value, label, label.time + home, label.distance + home)

    def _final_key(self, node: int, label: _Label) -> tuple[int, int]:
        """(objective value, tie-break) of a complete schedule ending at ``node``."""
        end, distance = label.time + self._home_leg(node), label.distance + self._home_leg(node)
        if self.objective == "makespan":
            return end, 0  # no tie-break
        if self.objective == "distance":
            return distance, end
        return label.cost, end

    def _solution(self, value: int, label: _Label, end: int, distance: int) -> ExactSolution:
        pickups = [0] * self.n
        dropoffs = [0] * self.n
        sequence = []
        while label.event is not None:
            j, kind = label.event
            (pickups if kind == PICKUP else dropoffs)[j] = label.time
            sequence.append(label.event)
            label = label.parent
        sequence.reverse()
        return ExactSolution(
            objective=self.objective,
            value=value,
            pickup_times=tuple(pickups),
            dropoff_times=tuple(dropoffs),
            sequence=sequence,
            distance=distance,
            end_time=end,
            release_times=tuple(self.release),
        )


def _dominates(a: _Label, b: _Label, slope: int | None) -> bool:
    """Whether ``a`` is at least as good as ``b`` on the same state (see the module docstring).

    A later ``a`` can still win when ``slope`` is not None: replay ``b``'s completion postponed by
    the delay. That keeps every release (no max_wait is left to break) and every future ride time;
    the on-board deadlines must absorb the delay. The cost grows by at most ``slope * delay`` and the
    end time by the delay, so ``a`` must be strictly cheaper to win the tie-break as well.
    """
    delay = a.time - b.time
    if delay <= 0:
        cheaper = a.cost <= b.cost
    elif slope is None:
        return False
    else:
        cheaper = a.cost + slope * delay < b.cost
    delay = max(delay, 0)
    return cheaper and all(mine >= theirs + delay for mine, theirs in zip(a.deadlines, b.deadlines))


def _insert(front: list[_Label], label: _Label, slope: int | None) -> None:
    """Add ``label`` to a Pareto front unless an existing label dominates it."""
    if any(_dominates(old, label, slope) for old in front):
        return
    front[:] = [old for old in front if not _dominates(label, old, slope)]
    front.append(label)
